//! The simulator's fast path (8 Gauss–Legendre points per segment) against the converged integral
//! (256 per segment) over the operating box, and the converged rule against a 1024-point rule.
//!
//! W is compared relative to itself. DP and T cross zero, so their errors are measured against their
//! gross integrals, r b ∫(|τ cos θ| + |σ sin θ|) dθ and r² b ∫|τ| dθ, the sizes of the terms that
//! cancel in them. Bound: 1% (issue 2); the measured worst case over a grid is about 0.55% (T, r =
//! 0.5 m, z = 0.5 r, slip ≈ −0.19, rebound 0.9), see `cargo run --release --example quad_error`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::quadrature::GaussLegendre;
use bekker_env_core::{SoilPreset, Wheel, WongReece};
use proptest::prelude::*;

struct Errors {
    w: f64,
    dp: f64,
    t: f64,
}

fn errors(test: &WongReece, reference: &WongReece, z: f64, slip: f64) -> Errors {
    let fine = GaussLegendre::new(1024).unwrap();
    let (r, b) = (reference.wheel().radius_m, reference.wheel().width_m);
    let f = test.forces(z, slip).unwrap();
    let c = reference.forces(z, slip).unwrap();
    let (t2, t1) = (c.exit_angle_rad, c.entry_angle_rad);
    let gross_dp = r
        * b
        * fine.integrate(t2, t1, |t| {
            let (sigma, tau) = reference.stresses(z, slip, t).unwrap();
            (tau * t.cos()).abs() + (sigma * t.sin()).abs()
        });
    let gross_t =
        r * r * b * fine.integrate(t2, t1, |t| reference.stresses(z, slip, t).unwrap().1.abs());
    Errors {
        w: ((f.normal_force_n - c.normal_force_n) / c.normal_force_n).abs(),
        dp: ((f.drawbar_pull_n - c.drawbar_pull_n) / gross_dp).abs(),
        t: ((f.soil_torque_nm - c.soil_torque_nm) / gross_t).abs(),
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn fast_path_is_within_one_percent_of_the_converged_integral(
        preset in prop::sample::select(SoilPreset::ALL.to_vec()),
        rebound in prop::bool::ANY,
        radius_m in 0.05f64..=0.5, width_m in 0.05f64..=0.5,
        z_frac in 1e-4f64..=0.5, slip in -0.9f64..=0.99,
    ) {
        let mut soil = preset.params();
        soil.rebound_ratio = if rebound { 0.9 } else { 0.0 };
        let wheel = Wheel { radius_m, width_m };
        let fast = WongReece::fast(wheel, soil).unwrap();
        let conv = WongReece::converged(wheel, soil).unwrap();
        let e = errors(&fast, &conv, z_frac * radius_m, slip);
        prop_assert!(e.w < 0.01 && e.dp < 0.01 && e.t < 0.01, "W {} DP {} T {}", e.w, e.dp, e.t);
    }
}

#[test]
fn converged_rule_is_converged() {
    // Doubling the converged rule four-fold changes nothing that matters: < 1e-5 of the gross sizes.
    for preset in SoilPreset::ALL {
        let wheel = Wheel {
            radius_m: 0.5,
            width_m: 0.2,
        };
        let mut soil = preset.params();
        soil.rebound_ratio = 0.9;
        let conv = WongReece::converged(wheel, soil).unwrap();
        let finer = WongReece::new(wheel, soil, 1024).unwrap();
        for z_frac in [0.01, 0.1, 0.5] {
            for slip in [-0.9, -0.19, 0.0, 0.3, 0.99] {
                let e = errors(&conv, &finer, z_frac * 0.5, slip);
                assert!(
                    e.w < 1e-5 && e.dp < 1e-5 && e.t < 1e-5,
                    "{z_frac} {slip}: {} {} {}",
                    e.w,
                    e.dp,
                    e.t
                );
            }
        }
    }
}
