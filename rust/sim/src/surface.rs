//! Friction surface map: piecewise-constant peak friction `mu_max` over progress intervals of each
//! lap, and a default elsewhere (SPEC §2, §6).

/// `mu` on `[start, end)` metres of progress, repeated every lap.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Zone {
    pub start: f64,
    pub end: f64,
    pub mu: f64,
}

/// The peak friction of a surface map nobody configured: the nominal road (`eta(1.2)`, SPEC §1).
pub const DEFAULT_MU: f64 = 1.2;

/// `mu_max` per lap position: `zones` (sorted by start, disjoint), `default_mu` elsewhere.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceMap {
    default_mu: f64,
    zones: Vec<Zone>,
}

fn check_mu(what: &str, mu: f64) -> Result<(), String> {
    if mu.is_finite() && mu > 0.0 && mu <= 2.0 {
        Ok(())
    } else {
        Err(format!("{what}: mu must be in (0, 2], got {mu}"))
    }
}

impl SurfaceMap {
    /// Validates `0 < mu <= 2`, `0 <= start < end`, and that no two zones overlap.
    pub fn new(default_mu: f64, zones: &[Zone]) -> Result<SurfaceMap, String> {
        check_mu("surface default", default_mu)?;
        let mut zones = zones.to_vec();
        for (i, z) in zones.iter().enumerate() {
            check_mu(&format!("surface zone {i}"), z.mu)?;
            if !(z.start.is_finite() && z.end.is_finite() && z.start >= 0.0 && z.start < z.end) {
                return Err(format!(
                    "surface zone {i}: needs 0 <= start < end, got start {} end {}",
                    z.start, z.end
                ));
            }
        }
        zones.sort_by(|a, b| a.start.total_cmp(&b.start));
        for w in zones.windows(2) {
            if w[1].start < w[0].end {
                return Err(format!(
                    "surface zones [{}, {}) and [{}, {}) overlap",
                    w[0].start, w[0].end, w[1].start, w[1].end
                ));
            }
        }
        Ok(SurfaceMap { default_mu, zones })
    }

    /// The same `mu` everywhere.
    pub fn uniform(mu: f64) -> Result<SurfaceMap, String> {
        SurfaceMap::new(mu, &[])
    }

    /// Checks that every zone lies inside one lap `[0, length]`.
    pub fn validate_for_length(&self, length: f64) -> Result<(), String> {
        match self.zones.iter().find(|z| z.end > length) {
            Some(z) => Err(format!(
                "surface zone [{}, {}) ends beyond the track length {length:.3} m",
                z.start, z.end
            )),
            None => Ok(()),
        }
    }

    pub fn default_mu(&self) -> f64 {
        self.default_mu
    }

    pub fn zones(&self) -> &[Zone] {
        &self.zones
    }

    /// `mu_max` at progress `theta` (already wrapped into the lap).
    pub fn mu_at(&self, theta: f64) -> f64 {
        // Zones are few (a handful per track): a linear scan beats anything clever.
        self.zones
            .iter()
            .find(|z| theta >= z.start && theta < z.end)
            .map_or(self.default_mu, |z| z.mu)
    }
}

impl Default for SurfaceMap {
    /// `DEFAULT_MU` everywhere.
    fn default() -> Self {
        SurfaceMap { default_mu: DEFAULT_MU, zones: Vec::new() }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lookup_and_validation() {
        let z = |start, end, mu| Zone { start, end, mu };
        let s = SurfaceMap::new(1.2, &[z(750.0, 850.0, 0.7), z(250.0, 300.0, 0.75)]).unwrap();
        assert_eq!(s.mu_at(0.0), 1.2);
        assert_eq!(s.mu_at(250.0), 0.75);
        assert_eq!(s.mu_at(299.999), 0.75);
        assert_eq!(s.mu_at(300.0), 1.2);
        assert_eq!(s.mu_at(800.0), 0.7);
        assert!(s.validate_for_length(923.0).is_ok());
        assert!(s.validate_for_length(800.0).is_err());
        assert!(SurfaceMap::new(1.2, &[z(0.0, 10.0, 2.5)]).unwrap_err().contains("mu"));
        assert!(SurfaceMap::new(0.0, &[]).is_err());
        assert!(SurfaceMap::new(1.0, &[z(10.0, 5.0, 1.0)]).is_err());
        assert!(SurfaceMap::new(1.0, &[z(0.0, 10.0, 1.0), z(5.0, 20.0, 0.8)]).unwrap_err().contains("overlap"));
        assert_eq!(SurfaceMap::default(), SurfaceMap::uniform(DEFAULT_MU).unwrap());
    }
}
