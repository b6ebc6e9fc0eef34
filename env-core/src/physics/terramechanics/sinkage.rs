//! The static single-wheel problem: the sinkage at which a wheel carries its load (Brent's
//! method on W(z) − load).

use super::{StaticSolution, WongReece, check_slip};
use crate::error::{CoreError, Result};

impl WongReece {
    /// Solves the static single-wheel problem: the sinkage z ∈ (0, r] whose normal force equals
    /// `load_n` (N) at slip λ, by Brent's bracketed root find on [0, r] (W(0) = 0 and W grows with
    /// z). Errors: a negative or non-finite load or slip ([`CoreError::InvalidInput`]); a load above
    /// what z = r carries ([`CoreError::LoadExceedsCapacity`]).
    pub fn solve_sinkage(&self, load_n: f64, slip: f64) -> Result<StaticSolution> {
        if !(load_n.is_finite() && load_n >= 0.0) {
            return Err(CoreError::input(
                "load",
                format!("{load_n} N must be finite and non-negative"),
            ));
        }
        check_slip(slip)?;
        let r = self.wheel.radius_m;
        if load_n == 0.0 {
            return Ok(StaticSolution::default());
        }
        let at_full = self.forces_unchecked(r, slip);
        if at_full.normal_force_n < load_n {
            return Err(CoreError::LoadExceedsCapacity {
                load_n,
                slip,
                capacity_n: at_full.normal_force_n,
            });
        }
        let sinkage_m = brent(
            |z| self.forces_unchecked(z, slip).normal_force_n - load_n,
            0.0,
            r,
            -load_n,
            at_full.normal_force_n - load_n,
            1e-13 * r,
        )?;
        Ok(StaticSolution {
            sinkage_m,
            forces: self.forces_unchecked(sinkage_m, slip),
        })
    }
}

/// Brent's method (Brent 1973, *Algorithms for Minimization without Derivatives*, ch. 4; the
/// `zbrent` form of *Numerical Recipes* §9.3) for f(x) = 0 on [a, b] with f(a)·f(b) ≤ 0.
pub(super) fn brent(
    f: impl Fn(f64) -> f64,
    mut a: f64,
    mut b: f64,
    mut fa: f64,
    mut fb: f64,
    xtol: f64,
) -> Result<f64> {
    const MAX_ITER: usize = 200;
    if fa == 0.0 {
        return Ok(a);
    }
    if fb == 0.0 {
        return Ok(b);
    }
    let (mut c, mut fc) = (b, fb);
    let (mut d, mut e) = (b - a, b - a);
    for _ in 0..MAX_ITER {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 0.5 * xtol;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            return Ok(b);
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            // Inverse quadratic interpolation, or the secant step when only two points differ.
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                (2.0 * m * s, 1.0 - s)
            } else {
                let q = fa / fc;
                let rr = fb / fc;
                (
                    s * (2.0 * m * q * (q - rr) - (b - a) * (rr - 1.0)),
                    (q - 1.0) * (rr - 1.0) * (s - 1.0),
                )
            };
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = d;
            }
        } else {
            d = m;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(m) };
        fb = f(b);
    }
    Err(CoreError::NoConvergence {
        solver: "Brent sinkage solve",
        iterations: MAX_ITER,
    })
}
