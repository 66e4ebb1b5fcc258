//! Forward-mode dual numbers: exact Jacobians of the model by evaluating it once on `Dual<N>`.
//!
//! `Scalar` is what the vehicle model is written against; `f64`, `Lanes<L>` and `Dual<N>` all
//! implement it, so the dynamics, the RK4 integrator and their derivatives are one piece of code.

#![allow(clippy::needless_range_loop)] // two arrays walked in step

use crate::math::{self, Lanes, Real};
use std::ops::{Add, Div, Mul, Neg, Sub};

/// The model's number type: `Real` plus the two transcendental functions the model uses.
pub trait Scalar: Real {
    fn sin_cos(self) -> (Self, Self);
    fn atan(self) -> Self;
}

/// `f64` and `Lanes<L>` take the branch-free kernels of `math` as they are.
macro_rules! scalar_via_math {
    ([$($generics:tt)*] $t:ty) => {
        impl<$($generics)*> Scalar for $t {
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                math::sin_cos(self)
            }
            #[inline(always)]
            fn atan(self) -> Self {
                math::atan(self)
            }
        }
    };
}
scalar_via_math!([] f64);
scalar_via_math!([const L: usize] Lanes<L>);

/// `v + sum_i d[i] e_i`, with `e_i` infinitesimal directions.
#[derive(Clone, Copy, Debug)]
pub struct Dual<const N: usize> {
    pub v: f64,
    pub d: [f64; N],
}

impl<const N: usize> Dual<N> {
    pub fn constant(v: f64) -> Self {
        Dual { v, d: [0.0; N] }
    }
    /// The independent variable number `i` with value `v`.
    pub fn variable(v: f64, i: usize) -> Self {
        let mut d = [0.0; N];
        d[i] = 1.0;
        Dual { v, d }
    }
    #[inline(always)]
    fn chain(self, v: f64, dfdx: f64) -> Self {
        let mut d = self.d;
        for x in d.iter_mut() {
            *x *= dfdx;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Add for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        let mut d = self.d;
        for i in 0..N {
            d[i] += o.d[i];
        }
        Dual { v: self.v + o.v, d }
    }
}

impl<const N: usize> Sub for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        let mut d = self.d;
        for i in 0..N {
            d[i] -= o.d[i];
        }
        Dual { v: self.v - o.v, d }
    }
}

impl<const N: usize> Mul for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, o: Self) -> Self {
        let mut d = [0.0; N];
        for i in 0..N {
            d[i] = self.d[i] * o.v + self.v * o.d[i];
        }
        Dual { v: self.v * o.v, d }
    }
}

impl<const N: usize> Div for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn div(self, o: Self) -> Self {
        let v = self.v / o.v;
        let mut d = [0.0; N];
        for i in 0..N {
            d[i] = (self.d[i] - v * o.d[i]) / o.v;
        }
        Dual { v, d }
    }
}

impl<const N: usize> Neg for Dual<N> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.chain(-self.v, -1.0)
    }
}

impl<const N: usize> Real for Dual<N> {
    fn splat(v: f64) -> Self {
        Dual::constant(v)
    }
    fn select_gt(a: Self, b: Self, t: Self, e: Self) -> Self {
        if a.v > b.v {
            t
        } else {
            e
        }
    }
    fn abs(self) -> Self {
        if self.v < 0.0 {
            -self
        } else {
            self
        }
    }
    fn max(self, o: Self) -> Self {
        if self.v > o.v {
            self
        } else {
            o
        }
    }
    fn min(self, o: Self) -> Self {
        if self.v < o.v {
            self
        } else {
            o
        }
    }
}

impl<const N: usize> Scalar for Dual<N> {
    fn sin_cos(self) -> (Self, Self) {
        let (s, c) = math::sin_cos(self.v);
        (self.chain(s, c), self.chain(c, -s))
    }
    fn atan(self) -> Self {
        self.chain(math::atan(self.v), 1.0 / (1.0 + self.v * self.v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_composite_function() {
        // f(x, y) = atan(x y) / (1 + sin x)
        let f = |x: Dual<2>, y: Dual<2>| (x * y).atan() / (Dual::splat(1.0) + x.sin_cos().0);
        let (x0, y0) = (0.7, -1.3);
        let r = f(Dual::variable(x0, 0), Dual::variable(y0, 1));
        let g = |x: f64, y: f64| (x * y).atan() / (1.0 + x.sin());
        let h = 1e-6;
        let dx = (g(x0 + h, y0) - g(x0 - h, y0)) / (2.0 * h);
        let dy = (g(x0, y0 + h) - g(x0, y0 - h)) / (2.0 * h);
        assert!((r.v - g(x0, y0)).abs() < 1e-15);
        assert!((r.d[0] - dx).abs() < 1e-8 && (r.d[1] - dy).abs() < 1e-8);
    }
}
