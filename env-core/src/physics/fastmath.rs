//! Branch-free polynomial `sin`/`cos` and `exp` for the wheel–soil quadrature, on eight lanes.
//!
//! The libm functions are correctly rounded over the whole real line, which costs range reduction,
//! branches and a call per node, and keeps the compiler from vectorising the quadrature loop. The
//! Wong–Reece integrands only need them on a bounded range: contact angles θ ∈ [−π/2, π/2] (a
//! sinkage z ≤ r puts θ1 ≤ π/2 and θ2 ≥ −π/2) and the shear mobilisation e^(−x) for x ≥ 0. On
//! those ranges these straight-line polynomials are accurate to about 1e-13 (bounds below, checked
//! by the tests against libm), far below the quadrature's own error.
//!
//! [`F64x8`] is eight f64 lanes whose every operation is a plain loop over the lanes, which the
//! compiler turns into SIMD instructions (two AVX2 or one AVX-512 operation per loop, SSE2 pairs
//! otherwise). No operation fuses a multiply and an add, so every instruction set gives the same
//! bits.

use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// Eight f64 lanes (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F64x8(pub [f64; 8]);

macro_rules! lanewise_binary {
    ($trait:ident, $method:ident, $op:tt) => {
        impl $trait for F64x8 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: Self) -> Self {
                let mut out = [0.0; 8];
                for ((o, a), b) in out.iter_mut().zip(self.0).zip(rhs.0) {
                    *o = a $op b;
                }
                Self(out)
            }
        }
        impl $trait<f64> for F64x8 {
            type Output = Self;
            #[inline(always)]
            fn $method(self, rhs: f64) -> Self {
                self.$method(Self::splat(rhs))
            }
        }
        impl $trait<F64x8> for f64 {
            type Output = F64x8;
            #[inline(always)]
            fn $method(self, rhs: F64x8) -> F64x8 {
                F64x8::splat(self).$method(rhs)
            }
        }
    };
}
lanewise_binary!(Add, add, +);
lanewise_binary!(Sub, sub, -);
lanewise_binary!(Mul, mul, *);

impl Neg for F64x8 {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self.map(|a| -a)
    }
}

impl AddAssign for F64x8 {
    #[inline(always)]
    fn add_assign(&mut self, rhs: Self) {
        *self = *self + rhs;
    }
}

impl F64x8 {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        Self([x; 8])
    }

    /// Eight lanes from a slice of exactly eight.
    #[inline(always)]
    pub fn from_slice(s: &[f64]) -> Self {
        let mut out = [0.0; 8];
        out.copy_from_slice(s);
        Self(out)
    }

    /// `f` on every lane.
    #[inline(always)]
    pub fn map(self, f: impl Fn(f64) -> f64) -> Self {
        let mut out = self.0;
        for o in &mut out {
            *o = f(*o);
        }
        Self(out)
    }

    /// Lanewise maximum with `x`.
    #[inline(always)]
    pub fn max(self, x: f64) -> Self {
        self.map(|a| if a > x { a } else { x })
    }

    /// Lanewise |a|.
    #[inline(always)]
    pub fn abs(self) -> Self {
        self.map(f64::abs)
    }

    /// Lanewise sgn a as ±1 (+1 for +0, like [`f64::signum`]).
    #[inline(always)]
    pub fn signum(self) -> Self {
        self.map(f64::signum)
    }

    /// 1 where the lane is > 0, else 0.
    #[inline(always)]
    pub fn positive_step(self) -> Self {
        self.map(|a| if a > 0.0 { 1.0 } else { 0.0 })
    }

    /// The sum of the lanes, in lane order (a fixed order, so the same bits everywhere).
    #[inline(always)]
    pub fn sum(self) -> f64 {
        self.0.iter().sum()
    }
}

/// 1/k! for k = 0 … 18, each the previous one divided by k.
const INV_FACTORIAL: [f64; 19] = {
    let mut c = [1.0; 19];
    let mut k = 1;
    while k < 19 {
        c[k] = c[k - 1] / k as f64;
        k += 1;
    }
    c
};

/// sin θ and cos θ for |θ| ≤ π/2 (+ 1e-9), by their Taylor series about 0 through θ¹⁷ and θ¹⁸
/// (Abramowitz & Stegun 4.3.65–66), evaluated in θ² by Horner's rule.
///
/// Truncation error at |θ| = π/2: |θ|¹⁹/19! = 4.4e-14 (sin) and |θ|²⁰/20! = 3.4e-15 (cos); with
/// rounding the absolute error is below 1e-13 on the range. Outside it the error grows quickly:
/// callers guarantee the range.
#[inline(always)]
pub fn sin_cos(theta: F64x8) -> (F64x8, F64x8) {
    let m = -(theta * theta);
    let f = &INV_FACTORIAL;
    // sin θ/θ = Σ (−θ²)^i/(2i + 1)!, cos θ = Σ (−θ²)^i/(2i)!, highest term first.
    let mut s = m * f[17] + f[15];
    for k in [13, 11, 9, 7, 5, 3, 1] {
        s = s * m + f[k];
    }
    let mut c = m * f[18] + f[16];
    for k in [14, 12, 10, 8, 6, 4, 2, 0] {
        c = c * m + f[k];
    }
    (theta * s, c)
}

/// e^(−x) for x ≥ 0 (x is clamped to [0, 700], beyond which e^(−x) < 1e-304 and the callers'
/// products vanish anyway). Cody–Waite reduction x = n ln 2 + t with |t| ≤ ln 2 / 2, e^(−t) by its
/// Taylor series through t¹² (truncation |t|¹³/13! = 1.6e-16), and the scale 2⁻ⁿ built in
/// the exponent bits (Muller, *Elementary Functions*, 3rd ed., §11.3). Relative error below 2e-15
/// (tests).
#[inline(always)]
pub fn exp_neg(x: F64x8) -> F64x8 {
    const LOG2E: f64 = std::f64::consts::LOG2_E;
    // ln 2 split so that n · LN2_HI is exact for |n| < 2¹¹ (fdlibm's constants).
    const LN2_HI: f64 = 6.931_471_803_691_238e-1;
    const LN2_LO: f64 = 1.908_214_929_270_587_7e-10;
    // 1.5 · 2⁵²: adding it rounds to an integer held in the low mantissa bits.
    const SHIFTER: f64 = 6_755_399_441_055_744.0;
    let y = -x.map(|a| a.clamp(0.0, 700.0));
    let shifted = y * LOG2E + SHIFTER;
    let n = shifted - SHIFTER;
    let t = (y - n * LN2_HI) - n * LN2_LO;
    // Horner in t with the coefficients 1/k!.
    let mut e = F64x8::splat(INV_FACTORIAL[12]);
    for c in INV_FACTORIAL[..12].iter().rev() {
        e = e * t + *c;
    }
    // 2ⁿ: n ∈ [−1010, 0] is in the low bits of `shifted`; add it to the exponent of 1.0.
    let scale = shifted.map(|s| {
        let n_bits = s.to_bits().wrapping_sub(SHIFTER.to_bits());
        f64::from_bits(1.0f64.to_bits().wrapping_add(n_bits << 52))
    });
    e * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sin_cos_matches_libm_on_the_contact_range() {
        let half_pi = std::f64::consts::FRAC_PI_2;
        let mut worst: f64 = 0.0;
        for i in 0..=200_000 {
            let t = -half_pi + 2.0 * half_pi * i as f64 / 200_000.0;
            let (s, c) = sin_cos(F64x8::splat(t));
            let (s, c) = (s.0[3], c.0[3]);
            worst = worst.max((s - t.sin()).abs()).max((c - t.cos()).abs());
        }
        assert!(worst < 1e-13, "worst absolute error {worst:e}");
    }

    #[test]
    fn exp_neg_matches_libm() {
        let e = |x: f64| exp_neg(F64x8::splat(x)).0[5];
        let mut worst: f64 = 0.0;
        for i in 0..=700_000 {
            let x = i as f64 * 1e-3;
            let exact = (-x).exp();
            worst = worst.max(((e(x) - exact) / exact).abs());
        }
        assert!(worst < 2e-15, "worst relative error {worst:e}");
        assert_eq!(e(0.0), 1.0);
        assert!(e(1e6) < 1e-300 && e(1e6) >= 0.0);
        assert_eq!(e(-1.0), 1.0, "negative arguments clamp to 0");
    }
}
