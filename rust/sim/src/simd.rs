//! The vector instruction set of the batch code (`batch`), chosen once per process: the widest
//! this CPU has, or the one the environment variable `ADMPCC_SIMD` names (`avx512`, `avx2`,
//! `scalar`), so that one machine can time and check every path. `scalar` is the baseline
//! x86-64 code (SSE2), what a CPU without AVX2 runs. The MPCC's generated C follows the same
//! choice (`admpcc.mpcc.codegen`, through the binding's `simd()`).

use std::sync::OnceLock;

/// The environment variable that forces the path.
pub const ENV: &str = "ADMPCC_SIMD";

/// A vector instruction set, widest first.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Simd {
    Avx512,
    Avx2,
    Scalar,
}

impl Simd {
    pub const ALL: [Simd; 3] = [Simd::Avx512, Simd::Avx2, Simd::Scalar];

    /// The name `ADMPCC_SIMD` takes.
    pub fn name(self) -> &'static str {
        match self {
            Simd::Avx512 => "avx512",
            Simd::Avx2 => "avx2",
            Simd::Scalar => "scalar",
        }
    }

    /// Whether this CPU runs it (`avx512`: AVX-512F).
    pub fn available(self) -> bool {
        #[cfg(target_arch = "x86_64")]
        {
            match self {
                Simd::Avx512 => std::arch::is_x86_feature_detected!("avx512f"),
                Simd::Avx2 => std::arch::is_x86_feature_detected!("avx2"),
                Simd::Scalar => true,
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            self == Simd::Scalar
        }
    }

    /// The widest this CPU runs.
    pub fn best() -> Simd {
        Simd::ALL.into_iter().find(|s| s.available()).unwrap_or(Simd::Scalar)
    }

    /// The path `value` of `ADMPCC_SIMD` asks for (`None` or empty: `best`); an unknown name or
    /// one this CPU lacks is an error that says what it has.
    pub fn choose(value: Option<&str>) -> Result<Simd, String> {
        let value = value.map(str::trim).unwrap_or("");
        if value.is_empty() {
            return Ok(Simd::best());
        }
        let names = Simd::ALL.map(Simd::name).join(", ");
        let simd = Simd::ALL.into_iter().find(|s| s.name() == value)
            .ok_or_else(|| format!("{ENV}={value:?} is none of {names} (or unset: the widest this CPU has)"))?;
        if !simd.available() {
            return Err(format!("{ENV}={value}: this CPU cannot run it; the widest it has is {}", Simd::best().name()));
        }
        Ok(simd)
    }
}

/// The path of this process: `Simd::choose` on `ADMPCC_SIMD` as it was at the first call.
pub fn selected() -> Result<Simd, String> {
    static SELECTED: OnceLock<Result<Simd, String>> = OnceLock::new();
    SELECTED.get_or_init(|| Simd::choose(std::env::var(ENV).ok().as_deref())).clone()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_choose_their_path_and_bad_ones_say_why() {
        assert_eq!(Simd::choose(None).unwrap(), Simd::best());
        assert_eq!(Simd::choose(Some(" ")).unwrap(), Simd::best());
        assert_eq!(Simd::choose(Some("scalar")).unwrap(), Simd::Scalar);
        for s in Simd::ALL {
            assert_eq!(Simd::choose(Some(s.name())).is_ok(), s.available(), "{s:?}");
            assert!(s.available() == (s >= Simd::best()), "{s:?} against the best {:?}", Simd::best());
        }
        let e = Simd::choose(Some("AVX2")).unwrap_err();
        assert!(e.contains("\"AVX2\" is none of avx512, avx2, scalar"), "{e}");
    }
}
