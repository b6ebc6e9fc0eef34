//! Gauss–Legendre quadrature rules, computed once at construction.

use crate::error::{CoreError, Result};

/// An n-point Gauss–Legendre rule on [-1, 1]: exact for polynomials of degree ≤ 2n − 1.
///
/// Nodes are the roots of the Legendre polynomial Pₙ, found by Newton's method from the
/// asymptotic guess cos(π(i − ¼)/(n + ½)) (Abramowitz & Stegun 25.4.29; Press et al.,
/// *Numerical Recipes* §4.6); weights wᵢ = 2 / ((1 − xᵢ²) Pₙ'(xᵢ)²).
#[derive(Debug, Clone, PartialEq)]
pub struct GaussLegendre {
    nodes: Vec<f64>,
    weights: Vec<f64>,
}

impl GaussLegendre {
    /// The most points a rule may have (beyond this the Newton start guesses lose accuracy and
    /// nothing in bekker needs more).
    pub const MAX_POINTS: usize = 1024;

    /// Builds the n-point rule; `n` must be in 1..=[`Self::MAX_POINTS`].
    pub fn new(n: usize) -> Result<Self> {
        if n == 0 || n > Self::MAX_POINTS {
            return Err(CoreError::config(
                "quadrature_points",
                format!("{n} is out of range: allowed [1, {}]", Self::MAX_POINTS),
            ));
        }
        let mut nodes = vec![0.0; n];
        let mut weights = vec![0.0; n];
        let nf = n as f64;
        for i in 0..n.div_ceil(2) {
            let mut x = (std::f64::consts::PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
            let mut dp = 1.0;
            for _ in 0..100 {
                // Three-term recurrence for P_n(x) and its derivative.
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let kf = k as f64;
                    let p2 = ((2.0 * kf - 1.0) * x * p1 - (kf - 1.0) * p0) / kf;
                    p0 = p1;
                    p1 = p2;
                }
                let (pn, pn_1) = if n == 1 { (x, 1.0) } else { (p1, p0) };
                dp = nf * (x * pn - pn_1) / (x * x - 1.0);
                let dx = pn / dp;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            if n == 1 {
                x = 0.0;
                dp = 1.0;
            }
            let w = 2.0 / ((1.0 - x * x) * dp * dp);
            nodes[i] = -x;
            nodes[n - 1 - i] = x;
            weights[i] = w;
            weights[n - 1 - i] = w;
        }
        Ok(Self { nodes, weights })
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// Always false: a rule has at least one point.
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Nodes on [-1, 1], ascending.
    pub fn nodes(&self) -> &[f64] {
        &self.nodes
    }

    /// Weights, summing to 2.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// ∫ₐᵇ f(x) dx by this rule.
    pub fn integrate(&self, a: f64, b: f64, mut f: impl FnMut(f64) -> f64) -> f64 {
        let (mid, half) = (0.5 * (a + b), 0.5 * (b - a));
        let sum: f64 = self
            .nodes
            .iter()
            .zip(&self.weights)
            .map(|(x, w)| w * f(mid + half * x))
            .sum();
        half * sum
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_for_polynomials_up_to_degree_2n_minus_1() {
        for n in [1, 2, 3, 5, 8, 16, 64] {
            let rule = GaussLegendre::new(n).unwrap();
            assert!((rule.weights().iter().sum::<f64>() - 2.0).abs() < 1e-13);
            for deg in 0..(2 * n) as i32 {
                // ∫_0^2 x^d dx = 2^(d+1)/(d+1)
                let exact = 2f64.powi(deg + 1) / f64::from(deg + 1);
                let got = rule.integrate(0.0, 2.0, |x| x.powi(deg));
                assert!(
                    (got - exact).abs() <= 1e-12 * exact,
                    "n={n} deg={deg}: {got} vs {exact}"
                );
            }
        }
    }

    #[test]
    fn known_three_point_rule() {
        // A&S Table 25.4: x = ±sqrt(3/5), 0; w = 5/9, 8/9.
        let rule = GaussLegendre::new(3).unwrap();
        assert!((rule.nodes()[2] - 0.6f64.sqrt()).abs() < 1e-15);
        assert!((rule.weights()[1] - 8.0 / 9.0).abs() < 1e-15);
    }

    #[test]
    fn zero_points_is_an_error() {
        assert!(GaussLegendre::new(0).is_err());
    }
}
