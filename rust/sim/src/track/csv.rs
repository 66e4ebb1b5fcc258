//! The centre-line files a track is read from (SPEC §2).

/// Parses a TUM FTM / F1TENTH centre-line CSV: `x_m, y_m, w_tr_right_m, w_tr_left_m`, comment
/// lines starting with `#`, an optional non-numeric header line, extra columns ignored.
pub fn parse_csv(text: &str) -> Result<[Vec<f64>; 4], String> {
    let mut cols: [Vec<f64>; 4] = Default::default();
    let mut seen_data = false;
    for (lineno, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let fields: Vec<&str> = line.split([',', ';']).map(str::trim).collect();
        let parsed: Result<Vec<f64>, _> = fields.iter().take(4).map(|f| f.parse::<f64>()).collect();
        match parsed {
            Ok(v) if v.len() == 4 => {
                for (c, val) in cols.iter_mut().zip(v) {
                    c.push(val);
                }
                seen_data = true;
            }
            _ if !seen_data && fields.iter().any(|f| f.parse::<f64>().is_err() && !f.is_empty() && f.chars().next().is_some_and(|c| c.is_alphabetic())) => {
                continue; // a header line
            }
            _ => {
                return Err(format!(
                    "line {}: expected 4 numbers x_m, y_m, w_tr_right_m, w_tr_left_m, got {:?}",
                    lineno + 1,
                    line
                ))
            }
        }
    }
    Ok(cols)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_tum_csv() {
        let cols = parse_csv("# x_m,y_m,w_tr_right_m,w_tr_left_m\n1,2,3,4\n5, 6, 7, 8\n").unwrap();
        assert_eq!(cols[0], vec![1.0, 5.0]);
        assert_eq!(cols[3], vec![4.0, 8.0]);
        assert!(parse_csv("x_m,y_m,w_tr_right_m,w_tr_left_m\n1,2,3,4\n").is_ok());
        assert!(parse_csv("1,2,3,4\n1,2,x,4\n").unwrap_err().contains("line 2"));
        assert!(parse_csv("1,2,3\n").is_err());
    }
}
