//! The paper's car: a dynamic bicycle with Pacejka "magic formula" lateral tyres (SPEC §1).
//!
//! State `x = [X, Y, phi, vx, vy, r, delta]` (m, m, rad, m/s, m/s, rad/s, rad), input
//! `u = [ddelta, Fa]` (steering rate rad/s, drive force N) and road-surface parameters
//! `eta = [Dr, Cr, Br, Df, Cf, Bf, Ca]` (the paper's order: rear then front Pacejka D, C, B, and the
//! drive-force gain). Slip angles use the restoring sign convention.
//!
//! Low speed: the slip angles are singular at `vx = 0`, so below `v_kin_hi` the lateral dynamics
//! blend (smoothstep in `vx`) into a kinematic bicycle whose `vy` and `r` relax to their kinematic
//! values with time constant `tau_kin`, and below `v_stop` the resisting forces (rolling resistance
//! and braking) fade out so that the car stops instead of reversing. At `vx >= v_kin_hi`
//! (1.5 m/s by default; the MPCC keeps `vx >= 2`) the model is exactly the paper's.

use crate::dual::Scalar;

pub const NX: usize = 7;
pub const NU: usize = 2;
pub const NETA: usize = 7;

pub type State<T> = [T; NX];
pub type Input<T> = [T; NU];
pub type Eta<T> = [T; NETA];

/// Shape factor `C` of the semi-empirical Pacejka fit used for `eta(mu_max)`.
pub const PACEJKA_C: f64 = 1.6411;
/// `B C D` of that fit: the cornering stiffness per unit load, independent of `mu_max`.
pub const PACEJKA_BCD: f64 = 22.303;
/// Drive-force gain `Ca` of the nominal surface.
pub const DRIVE_GAIN: f64 = 0.9459;

/// The vehicle parameters, written once for the Rust core and the Python binding. Each entry:
/// the Rust field, the name in Python and in error messages, the default (the paper's car,
/// SPEC §1), the rule `VehicleParams::validate` applies (`Positive`: finite and > 0;
/// `NonNegative`: finite and >= 0) and a one-line documentation with units.
///
/// `with_vehicle_params!(then)` expands to `then! { field, Name, default, Rule, "doc"; ... }`:
/// this module builds `VehicleParams` and `PARAMS` from it, `python/vehicle.rs` the Python class.
macro_rules! with_vehicle_params {
    ($then:ident) => {
        $then! {
            m, m, 1225.887, Positive, "Mass, kg.";
            iz, Iz, 1560.3729, Positive, "Yaw moment of inertia, kg m².";
            lf, lf, 0.88392, Positive, "Distance from the centre of gravity to the front axle, m.";
            lr, lr, 1.50876, Positive, "Distance from the centre of gravity to the rear axle, m.";
            cr0, Cr0, 2.3451, NonNegative, "Rolling resistance, N.";
            cr2, Cr2, 0.0095, NonNegative, "Drag coefficient (drag force Cr2 vx²), N s²/m².";
            g, g, 9.81, Positive, "Gravitational acceleration, m/s².";
            delta_max, delta_max, 0.4189, Positive, "Steering angle limit |delta|, rad.";
            ddelta_max, ddelta_max, 0.4, Positive, "Steering rate limit |ddelta|, rad/s.";
            accel_max, accel_max, 3.5, Positive, "Drive and brake force limit as an acceleration (|Fa| <= accel_max m), m/s².";
            v_kin_lo, v_kin_lo, 0.5, NonNegative, "Speed below which the lateral dynamics are fully kinematic, m/s.";
            v_kin_hi, v_kin_hi, 1.5, Positive, "Speed from which the model is exactly the paper's dynamic bicycle, m/s.";
            v_stop, v_stop, 0.5, Positive, "Speed below which rolling resistance and braking fade out, m/s.";
            tau_kin, tau_kin, 0.05, Positive, "Time constant of vy and r towards their kinematic values at low speed, s.";
        }
    };
}
#[cfg(feature = "python")]
pub(crate) use with_vehicle_params;

/// What `VehicleParams::validate` requires of a field.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rule {
    /// Finite and > 0.
    Positive,
    /// Finite and >= 0.
    NonNegative,
}

impl Rule {
    /// `None` if `v` satisfies the rule, else what it must be (for the error message).
    fn violated(self, v: f64) -> Option<&'static str> {
        match self {
            Rule::Positive if !(v.is_finite() && v > 0.0) => Some("finite and > 0"),
            Rule::NonNegative if !(v.is_finite() && v >= 0.0) => Some("finite and >= 0"),
            _ => None,
        }
    }
}

/// One vehicle parameter: its name (the attribute in Python), default, rule and documentation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Param {
    pub name: &'static str,
    pub default: f64,
    pub rule: Rule,
    pub doc: &'static str,
}

macro_rules! define_vehicle_params {
    ($($field:ident, $name:ident, $default:tt, $rule:ident, $doc:tt;)*) => {
        /// The car's parameters (SPEC §1; the defaults are the paper's car). `validate` checks
        /// them; every model function expects parameters that pass it.
        #[derive(Clone, Debug, PartialEq)]
        pub struct VehicleParams {
            $(#[doc = $doc] pub $field: f64,)*
        }

        impl Default for VehicleParams {
            fn default() -> Self {
                VehicleParams { $($field: $default,)* }
            }
        }

        /// Every parameter, in the order of `VehicleParams::values`.
        pub const PARAMS: [Param; NPARAMS] = [
            $(Param { name: stringify!($name), default: $default, rule: Rule::$rule, doc: $doc },)*
        ];

        /// The number of vehicle parameters.
        pub const NPARAMS: usize = [$(stringify!($name)),*].len();

        impl VehicleParams {
            /// The fields' values in the order of `PARAMS`.
            pub fn values(&self) -> [f64; NPARAMS] {
                [$(self.$field),*]
            }

            /// The parameters with `values` in the order of `PARAMS` (not validated).
            pub fn from_values(values: [f64; NPARAMS]) -> Self {
                let [$($field),*] = values;
                VehicleParams { $($field),* }
            }
        }
    };
}
with_vehicle_params!(define_vehicle_params);

impl VehicleParams {
    /// Wheelbase `L = lf + lr`, m.
    pub fn wheelbase(&self) -> f64 {
        self.lf + self.lr
    }
    /// Static axle loads `(Fz_f, Fz_r) = (m g lr / L, m g lf / L)`, N.
    pub fn axle_loads(&self) -> (f64, f64) {
        let l = self.wheelbase();
        (self.m * self.g * self.lr / l, self.m * self.g * self.lf / l)
    }
    /// Drive and brake force limit `accel_max m`, N.
    pub fn fa_max(&self) -> f64 {
        self.accel_max * self.m
    }

    /// Checks every field against its rule (`PARAMS`), then `v_kin_lo < v_kin_hi`. The error
    /// names the first bad field: those that must be positive first, then the others, each
    /// group in the order of `PARAMS`.
    pub fn validate(&self) -> Result<(), String> {
        let values = self.values();
        for rule in [Rule::Positive, Rule::NonNegative] {
            for (p, &v) in PARAMS.iter().zip(&values).filter(|(p, _)| p.rule == rule) {
                if let Some(want) = rule.violated(v) {
                    return Err(format!("vehicle parameter {} must be {want}, got {v}", p.name));
                }
            }
        }
        if self.v_kin_lo >= self.v_kin_hi {
            return Err(format!(
                "vehicle parameter v_kin_lo ({}) must be below v_kin_hi ({})",
                self.v_kin_lo, self.v_kin_hi
            ));
        }
        Ok(())
    }
}

/// `eta(mu_max)`: D = mu_max, C = 1.6411, B = 22.303 / (C mu_max) on both axles, Ca = 0.9459.
/// Precondition: `mu_max` finite and > 0 (`checked_eta_from_mu` checks it).
pub fn eta_from_mu(mu_max: f64) -> Eta<f64> {
    let b = PACEJKA_BCD / (PACEJKA_C * mu_max);
    [mu_max, PACEJKA_C, b, mu_max, PACEJKA_C, b, DRIVE_GAIN]
}

/// `eta_from_mu` for a `mu_max` from outside: an error unless it is finite and > 0.
pub fn checked_eta_from_mu(mu_max: f64) -> Result<Eta<f64>, String> {
    if !(mu_max.is_finite() && mu_max > 0.0) {
        return Err(format!("mu must be finite and > 0, got {mu_max}"));
    }
    Ok(eta_from_mu(mu_max))
}

/// The peak friction an `eta` implies: `(D_f, D_r, their mean weighted by the static axle loads)`.
pub fn effective_peak_friction(p: &VehicleParams, eta: &Eta<f64>) -> (f64, f64, f64) {
    let (fzf, fzr) = p.axle_loads();
    let (dr, df) = (eta[0], eta[3]);
    (df, dr, (fzf * df + fzr * dr) / (fzf + fzr))
}

/// Checks that `eta` is finite with positive D, C, B and Ca.
pub fn validate_eta(eta: &Eta<f64>) -> Result<(), String> {
    const NAMES: [&str; NETA] = ["Dr", "Cr", "Br", "Df", "Cf", "Bf", "Ca"];
    for (name, v) in NAMES.iter().zip(eta) {
        if !(v.is_finite() && *v > 0.0) {
            return Err(format!("eta.{name} must be finite and > 0, got {v}"));
        }
    }
    Ok(())
}

/// Slip angles `(alpha_f, alpha_r)`; `vx` is floored at a small value where the kinematic
/// blend has already taken over, so that the quotient stays finite at a standstill.
#[inline(always)]
fn slip_angles<T: Scalar>(p: &VehicleParams, x: &State<T>) -> (T, T) {
    let vx = x[3].max(T::splat(0.1 * p.v_kin_lo.max(0.1)));
    let (vy, r, delta) = (x[4], x[5], x[6]);
    let alpha_f = delta - ((vy + T::splat(p.lf) * r) / vx).atan();
    let alpha_r = ((T::splat(p.lr) * r - vy) / vx).atan();
    (alpha_f, alpha_r)
}

#[inline(always)]
fn magic_formula<T: Scalar>(d: T, c: T, b: T, alpha: T) -> T {
    d * (c * (b * alpha).atan()).sin_cos().0
}

/// Tyre friction utilisation `(mu_f, mu_r)` at a state: the lateral force over the axle load
/// (learning features of PaIML).
#[inline(always)]
pub fn tyre_friction<T: Scalar>(p: &VehicleParams, x: &State<T>, eta: &Eta<T>) -> (T, T) {
    let (alpha_f, alpha_r) = slip_angles(p, x);
    (
        magic_formula(eta[3], eta[4], eta[5], alpha_f),
        magic_formula(eta[0], eta[1], eta[2], alpha_r),
    )
}

#[inline(always)]
fn smoothstep<T: Scalar>(t: T) -> T {
    let t = t.max(T::splat(0.0)).min(T::splat(1.0));
    t * t * (T::splat(3.0) - T::splat(2.0) * t)
}

/// Continuous-time dynamics `dx/dt = f(x, u; eta)`.
#[inline(always)]
pub fn dynamics<T: Scalar>(p: &VehicleParams, x: &State<T>, u: &Input<T>, eta: &Eta<T>) -> State<T> {
    let (phi, vx, vy, r, delta) = (x[2], x[3], x[4], x[5], x[6]);
    let m = T::splat(p.m);
    let (fzf, fzr) = p.axle_loads();
    let (mu_f, mu_r) = tyre_friction(p, x, eta);
    let ffy = T::splat(fzf) * mu_f;
    let fry = T::splat(fzr) * mu_r;

    // Resisting forces fade out below v_stop so that a stopped car stays stopped.
    let stop = smoothstep(vx / T::splat(p.v_stop));
    let drive = eta[6] * u[1];
    let zero = T::splat(0.0);
    let fx = drive.max(zero) + stop * (drive.min(zero) - T::splat(p.cr0)) - T::splat(p.cr2) * vx * vx;

    let (sin_phi, cos_phi) = phi.sin_cos();
    let (sin_d, cos_d) = delta.sin_cos();
    let dvx_dyn = (fx - ffy * sin_d + m * vy * r) / m;
    let dvy_dyn = (fry + ffy * cos_d - m * vx * r) / m;
    let dr_dyn = (T::splat(p.lf) * ffy * cos_d - T::splat(p.lr) * fry) / T::splat(p.iz);

    let w = smoothstep((vx - T::splat(p.v_kin_lo)) / T::splat(p.v_kin_hi - p.v_kin_lo));
    let tan_d = sin_d / cos_d;
    let inv_tau = T::splat(1.0 / p.tau_kin);
    let l = T::splat(p.wheelbase());
    let dvx_kin = fx / m;
    let dvy_kin = (T::splat(p.lr) * vx * tan_d / l - vy) * inv_tau;
    let dr_kin = (vx * tan_d / l - r) * inv_tau;
    let one = T::splat(1.0);
    let blend = |dynamic: T, kinematic: T| w * dynamic + (one - w) * kinematic;

    [
        vx * cos_phi - vy * sin_phi,
        vx * sin_phi + vy * cos_phi,
        r,
        blend(dvx_dyn, dvx_kin),
        blend(dvy_dyn, dvy_kin),
        blend(dr_dyn, dr_kin),
        u[0],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eta_of_mu_keeps_cornering_stiffness() {
        for mu in [0.5, 0.8, 1.2, 1.3] {
            let e = eta_from_mu(mu);
            assert!((e[0] * e[1] * e[2] - PACEJKA_BCD).abs() < 1e-12);
            assert!((e[2] - 13.590 / mu).abs() < 1e-3 / mu);
        }
    }

    /// A hand calculation at a cornering state (numbers worked out from SPEC §1 with libm).
    #[test]
    fn dynamics_match_hand_calculation() {
        let p = VehicleParams::default();
        let eta = eta_from_mu(1.2);
        let x = [3.0, -2.0, 0.3, 15.0, 0.4, 0.2, 0.05];
        let u = [0.1, 1500.0];
        let f = dynamics(&p, &x, &u, &eta);
        let l = p.lf + p.lr;
        let (fzf, fzr) = (p.m * p.g * p.lr / l, p.m * p.g * p.lf / l);
        let af = 0.05 - ((0.4f64 + p.lf * 0.2) / 15.0).atan();
        let ar = ((p.lr * 0.2 - 0.4f64) / 15.0).atan();
        let ffy = fzf * eta[3] * (eta[4] * (eta[5] * af).atan()).sin();
        let fry = fzr * eta[0] * (eta[1] * (eta[2] * ar).atan()).sin();
        let fx = eta[6] * 1500.0 - p.cr0 - p.cr2 * 225.0;
        let expect = [
            15.0 * 0.3f64.cos() - 0.4 * 0.3f64.sin(),
            15.0 * 0.3f64.sin() + 0.4 * 0.3f64.cos(),
            0.2,
            (fx - ffy * 0.05f64.sin() + p.m * 0.4 * 0.2) / p.m,
            (fry + ffy * 0.05f64.cos() - p.m * 15.0 * 0.2) / p.m,
            (p.lf * ffy * 0.05f64.cos() - p.lr * fry) / p.iz,
            0.1,
        ];
        for i in 0..NX {
            assert!((f[i] - expect[i]).abs() < 1e-12 * (1.0 + expect[i].abs()), "component {i}");
        }
        // Numbers worked out by hand for this state: axle loads and front slip angle.
        assert!((fzf - 7583.24).abs() < 0.01 && (fzr - 4442.71).abs() < 0.01);
        assert!((af - 0.0115667).abs() < 1e-6);
    }

    #[test]
    fn parameter_list_matches_the_struct() {
        let p = VehicleParams::default();
        assert_eq!(NPARAMS, 14);
        assert_eq!(PARAMS.map(|f| f.default), p.values());
        assert_eq!(VehicleParams::from_values(p.values()), p);
        let names = PARAMS.map(|f| f.name);
        assert_eq!(&names[..3], &["m", "Iz", "lf"]);
        assert!(names.iter().enumerate().all(|(i, n)| !names[..i].contains(n)), "names are distinct");
        // Each entry of `values` is a field of its own: changing one changes exactly that entry.
        for i in 0..NPARAMS {
            let mut v = p.values();
            v[i] += 1.0;
            let q = VehicleParams::from_values(v);
            assert_eq!(q.values().iter().zip(p.values()).filter(|(a, b)| **a != *b).count(), 1);
        }
        assert!(p.validate().is_ok());
        assert!((p.wheelbase() - 2.39268).abs() < 1e-12 && (p.fa_max() - 3.5 * 1225.887).abs() < 1e-9);
    }

    #[test]
    fn validation_names_the_first_bad_field() {
        let with = |name: &str, v: f64, base: VehicleParams| {
            let mut values = base.values();
            values[PARAMS.iter().position(|p| p.name == name).unwrap()] = v;
            VehicleParams::from_values(values)
        };
        let d = VehicleParams::default;
        assert_eq!(with("m", -5.0, d()).validate().unwrap_err(), "vehicle parameter m must be finite and > 0, got -5");
        assert_eq!(with("Cr0", -1.0, d()).validate().unwrap_err(), "vehicle parameter Cr0 must be finite and >= 0, got -1");
        assert!(with("Cr2", 0.0, d()).validate().is_ok() && with("v_kin_lo", 0.0, d()).validate().is_ok());
        assert!(with("tau_kin", f64::NAN, d()).validate().unwrap_err().contains("tau_kin"));
        // A field that must be positive is named before an earlier one that must be >= 0.
        assert!(with("Cr0", -1.0, with("g", 0.0, d())).validate().unwrap_err().contains("parameter g "));
        assert!(with("v_kin_lo", 2.0, d()).validate().unwrap_err().contains("below v_kin_hi"));
    }

    #[test]
    fn checked_eta_from_mu_refuses_non_positive_friction() {
        assert_eq!(checked_eta_from_mu(0.8).unwrap(), eta_from_mu(0.8));
        for mu in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            assert!(checked_eta_from_mu(mu).unwrap_err().starts_with("mu must be finite and > 0"));
        }
    }

    #[test]
    fn standstill_is_finite_and_does_not_reverse() {
        let p = VehicleParams::default();
        let eta = eta_from_mu(1.0);
        let x = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.2];
        let f = dynamics(&p, &x, &[0.0, -3000.0], &eta);
        assert!(f.iter().all(|v| v.is_finite()));
        assert_eq!(f[3], 0.0, "braking at a standstill must not push the car backwards");
    }
}
