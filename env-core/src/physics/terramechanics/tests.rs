//! Unit tests of the module (they reach its private items).

use proptest::prelude::*;

#[cfg(target_arch = "x86_64")]
use super::pass::simd;
use super::sinkage::brent;
use super::*;

/// The quadrature as first written: libm `sin_cos`/`cos`/`exp_m1`, the rear σ from its own
/// cosine, node by node. The reference of the vectorised pass.
fn forces_libm(m: &WongReece, z: f64, slip: f64) -> ContactForces {
    let g = m.geometry(z, slip);
    let (mut sum_w, mut sum_dp, mut sum_t) = (0.0, 0.0, 0.0);
    for (lo, hi, rear) in [(g.theta2, g.theta_m, true), (g.theta_m, g.theta1, false)] {
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        if half <= 0.0 {
            continue;
        }
        let (mut w_acc, mut dp_acc, mut t_acc) = (0.0, 0.0, 0.0);
        for (x, wt) in m.rule.nodes().iter().zip(m.rule.weights()) {
            let theta = mid + half * x;
            let (sin_t, cos_t) = theta.sin_cos();
            let sigma = m.normal_stress_at(&g, theta, cos_t, rear);
            let tau = m.shear_stress_at(&g, theta, sin_t, sigma);
            w_acc += wt * (sigma * cos_t + tau * sin_t);
            dp_acc += wt * (tau * cos_t - sigma * sin_t);
            t_acc += wt * tau;
        }
        sum_w += half * w_acc;
        sum_dp += half * dp_acc;
        sum_t += half * t_acc;
    }
    let (r, rb) = (m.wheel.radius_m, m.wheel.radius_m * m.wheel.width_m);
    ContactForces {
        normal_force_n: rb * sum_w,
        drawbar_pull_n: rb * sum_dp,
        soil_torque_nm: r * rb * sum_t,
        entry_angle_rad: g.theta1,
        exit_angle_rad: g.theta2,
        peak_stress_angle_rad: g.theta_m,
    }
}

fn any_model() -> impl Strategy<Value = WongReece> {
    (
        prop::sample::select(crate::physics::soil::SoilPreset::ALL.to_vec()),
        prop::bool::ANY,
        0.05f64..=0.5,
        0.05f64..=0.5,
        prop::sample::select(vec![1.0, 0.8, 1.3]),
        prop::sample::select(vec![4usize, 8, 13]),
        prop::sample::select(vec![0.0, 0.78]),
    )
        .prop_map(|(preset, rebound, radius_m, width_m, n, points, n1)| {
            let mut soil = preset.params();
            soil.rebound_ratio = if rebound { 0.9 } else { 0.0 };
            soil.sinkage_exponent = n;
            soil.slip_sinkage_exponent = n1;
            WongReece::new(Wheel { radius_m, width_m }, soil, points).unwrap()
        })
}

/// The AVX2 build of the pass gives the same bits as the baseline build (no fused
/// multiply-adds, the same operation order).
#[test]
#[cfg(target_arch = "x86_64")]
fn every_instruction_set_gives_the_same_bits() {
    if !std::arch::is_x86_feature_detected!("avx2") {
        return;
    }
    for (preset, n1) in crate::physics::soil::SoilPreset::ALL
        .into_iter()
        .flat_map(|p| [(p, 0.0), (p, 0.78)])
    {
        let mut soil = preset.params();
        soil.rebound_ratio = 0.9;
        soil.slip_sinkage_exponent = n1;
        let m = WongReece::fast(Wheel::default(), soil).unwrap();
        for i in 0..200 {
            let z = m.wheel.radius_m * (i as f64 + 0.5) / 200.0;
            let slip = -1.0 + 2.0 * ((i * 37) % 200) as f64 / 199.0;
            let dig = ((i * 53) % 200) as f64 / 199.0;
            assert_eq!(
                m.evaluate_inline::<true, false>(z, slip, 0.0),
                simd::evaluate_avx2::<true, false>(&m, z, slip, 0.0),
                "z {z}, slip {slip}"
            );
            assert_eq!(
                m.evaluate_inline::<true, true>(z, slip, dig),
                simd::evaluate_avx2::<true, true>(&m, z, slip, dig),
                "z {z}, slip {slip}, digging slip {dig}"
            );
        }
    }
}

#[test]
fn zero_slip_resistance_table_matches_the_direct_drawbar_pull() {
    for preset in crate::physics::soil::SoilPreset::ALL {
        for n in [1.0, 0.8, 1.3] {
            let mut soil = preset.params();
            soil.sinkage_exponent = n;
            let m = WongReece::fast(Wheel::default(), soil).unwrap();
            let r = m.wheel.radius_m;
            for i in 0..=600 {
                // z from 1e-4 r to r, log-spaced.
                let z = r * 10f64.powf(-4.0 + 4.0 * i as f64 / 600.0);
                let direct = -m.forces_unchecked(z, 0.0).drawbar_pull_n;
                let table = m.zero_slip_resistance(z);
                let tolerance = if z >= 0.01 * r {
                    1e-3 * direct.abs()
                } else {
                    1e-4
                };
                assert!(
                    (table - direct).abs() <= tolerance,
                    "{preset:?} n {n} z {z}: {table} vs {direct}"
                );
            }
        }
    }
}

#[test]
fn zero_slip_stiffness_table_matches_the_direct_partial() {
    for preset in crate::physics::soil::SoilPreset::ALL {
        for n in [1.0, 0.8, 1.3] {
            for rebound in [0.0, 0.9] {
                let mut soil = preset.params();
                soil.sinkage_exponent = n;
                soil.rebound_ratio = rebound;
                let m = WongReece::fast(Wheel::default(), soil).unwrap();
                let r = m.wheel.radius_m;
                for i in 0..=1200 {
                    // z from 1e-6 r to r, log-spaced.
                    let z = r * 10f64.powf(-6.0 + 6.0 * i as f64 / 1200.0);
                    let direct = m.forces_and_partials_unchecked(z, 0.0).1.normal_force_dz;
                    let table = m.zero_slip_stiffness(z);
                    assert!(
                        (table - direct).abs() <= 1e-4 * direct.abs(),
                        "{preset:?} n {n} κ {rebound} z {z}: {table} vs {direct}"
                    );
                }
            }
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    /// The vectorised pass computes the same sums as the node-by-node libm one: the only
    /// difference is the polynomial sin/cos/exp (< 1e-13), so they agree to 1e-10 of the
    /// gross size r b k r⁰ … (here: of |W| + |DP| + |T|/r, at least 1e-12 N).
    #[test]
    fn fast_pass_matches_the_libm_quadrature(
        m in any_model(), z_frac in 1e-4f64..=1.0, slip in -1.0f64..=1.0,
    ) {
        let z = z_frac * m.wheel.radius_m;
        let a = m.forces_unchecked(z, slip);
        let b = forces_libm(&m, z, slip);
        let size = b.normal_force_n.abs() + b.drawbar_pull_n.abs()
            + b.soil_torque_nm.abs() / m.wheel.radius_m + 1e-12;
        for (x, y) in [
            (a.normal_force_n, b.normal_force_n),
            (a.drawbar_pull_n, b.drawbar_pull_n),
            (a.soil_torque_nm / m.wheel.radius_m, b.soil_torque_nm / m.wheel.radius_m),
        ] {
            prop_assert!((x - y).abs() <= 1e-10 * size, "{x} vs {y} (z {z}, slip {slip})");
        }
        prop_assert_eq!(a, m.forces_and_partials_unchecked(z, slip).0);
    }

    /// The analytic partials agree with central differences of the same quadrature
    /// (step 1e-6 of the variable's range; agreement to 1e-5 of the gross size per unit).
    #[test]
    fn partials_match_central_differences(
        m in any_model(), z_frac in 0.01f64..=0.95, slip in -0.97f64..=0.97,
    ) {
        let r = m.wheel.radius_m;
        let z = z_frac * r;
        let (f, p) = m.forces_and_partials_unchecked(z, slip);
        let triple = |c: ContactForces| [c.normal_force_n, c.drawbar_pull_n, c.soil_torque_nm / r];
        let (hz, hs) = (1e-6 * r, 1e-6);
        let dz = |k: usize| {
            (triple(m.forces_unchecked(z + hz, slip))[k]
                - triple(m.forces_unchecked(z - hz, slip))[k]) / (2.0 * hz)
        };
        let ds = |k: usize| {
            (triple(m.forces_unchecked(z, slip + hs))[k]
                - triple(m.forces_unchecked(z, slip - hs))[k]) / (2.0 * hs)
        };
        let size = triple(f).iter().map(|x| x.abs()).sum::<f64>() + 1e-9;
        let analytic_z = [p.normal_force_dz, p.drawbar_pull_dz, p.soil_torque_dz / r];
        let analytic_s = [p.normal_force_dslip, p.drawbar_pull_dslip, p.soil_torque_dslip / r];
        for k in 0..3 {
            let (a, n) = (analytic_z[k], dz(k));
            prop_assert!((a - n).abs() <= 1e-5 * size / z + 1e-6 * n.abs(),
                "d/dz [{k}]: {a} vs {n} (z {z}, slip {slip})");
            let (a, n) = (analytic_s[k], ds(k));
            prop_assert!((a - n).abs() <= 1e-5 * size + 1e-6 * n.abs(),
                "d/dslip [{k}]: {a} vs {n} (z {z}, slip {slip})");
        }
    }
}

fn model() -> WongReece {
    WongReece::converged(Wheel::default(), SoilParams::default()).unwrap()
}

#[test]
fn no_sinkage_no_force() {
    assert_eq!(model().forces(0.0, 0.3).unwrap(), ContactForces::default());
}

#[test]
fn continuous_through_zero_slip() {
    // Both branches of ρ(λ) give ρ = 1 and dρ/dλ = −1 at λ = 0, so the forces' one-sided
    // difference quotients agree to O(h).
    let m = model();
    let h = 1e-6;
    let (lo, mid, hi) = (
        m.forces(0.02, -h).unwrap(),
        m.forces(0.02, 0.0).unwrap(),
        m.forces(0.02, h).unwrap(),
    );
    for (a, b, c) in [
        (lo.soil_torque_nm, mid.soil_torque_nm, hi.soil_torque_nm),
        (lo.drawbar_pull_n, mid.drawbar_pull_n, hi.drawbar_pull_n),
    ] {
        let left = (b - a) / h;
        let right = (c - b) / h;
        assert!(
            (left - right).abs() <= 1e-3 * left.abs().max(1.0),
            "{left} vs {right}"
        );
    }
}

#[test]
fn locked_wheel_mobilises_full_shear() {
    // At λ = −1, |j| → ∞ away from θ1, so τ = −(c + σ tan φ): T = −r²b∫(c + σ tan φ)dθ.
    let m = model();
    let z = 0.02;
    let f = m.forces(z, -1.0).unwrap();
    let g = m.geometry(z, -1.0);
    let soil = m.soil();
    let r = m.wheel().radius_m;
    let b = m.wheel().width_m;
    let rule = GaussLegendre::new(256).unwrap();
    let strength = |t: f64, rear: bool| {
        soil.cohesion_pa + m.normal_stress_at(&g, t, t.cos(), rear) * m.tan_phi
    };
    let expected = -r
        * r
        * b
        * (rule.integrate(g.theta2, g.theta_m, |t| strength(t, true))
            + rule.integrate(g.theta_m, g.theta1, |t| strength(t, false)));
    assert!((f.soil_torque_nm - expected).abs() < 1e-3 * expected.abs());
}

#[test]
fn out_of_domain_inputs_are_named() {
    let m = model();
    let e = m.forces(f64::NAN, 0.1).unwrap_err().to_string();
    assert!(e.contains("`sinkage`"), "{e}");
    let e = m.forces(0.01, 1.5).unwrap_err().to_string();
    assert!(e.contains("`slip`"), "{e}");
    let e = m.solve_sinkage(-1.0, 0.1).unwrap_err().to_string();
    assert!(e.contains("`load`"), "{e}");
}

#[test]
fn overload_is_an_error_not_a_panic() {
    let err = model().solve_sinkage(1e6, 0.2).unwrap_err();
    match err {
        CoreError::LoadExceedsCapacity { capacity_n, .. } => assert!(capacity_n < 1e6),
        other => panic!("unexpected {other:?}"),
    }
}

#[test]
fn brent_finds_a_cubic_root() {
    let f = |x: f64| x * x * x - 2.0;
    let root = brent(f, 0.0, 2.0, f(0.0), f(2.0), 1e-14).unwrap();
    assert!((root - 2f64.cbrt()).abs() < 1e-13);
}

/// Slip-sinkage (docs/physics.md, "Slip-sinkage"): with n(λ) = n + n₁|λ| the static sinkage grows
/// with the slip as the exponent's rise says, and is the plain model's at zero slip. Expected
/// numbers: the plain model's own sinkage at n = 1 + n₁ λ (an independent evaluation, the soil's
/// exponent overridden), which the slip-dependent exponent must reproduce.
#[test]
fn slip_sinkage_is_the_plain_model_at_the_slip_s_exponent() {
    let wheel = Wheel::default();
    let soil = SoilParams {
        slip_sinkage_exponent: 0.78,
        ..SoilParams::default()
    };
    let m = WongReece::converged(wheel, soil).unwrap();
    let plain = WongReece::converged(wheel, SoilParams::default()).unwrap();
    let load = 32.4;
    let z0 = m.solve_sinkage(load, 0.0).unwrap().sinkage_m;
    assert_eq!(z0, plain.solve_sinkage(load, 0.0).unwrap().sinkage_m);
    for slip in [0.3, 0.6, -0.4] {
        let at = SoilParams {
            sinkage_exponent: 1.0 + 0.78 * f64::abs(slip),
            ..SoilParams::default()
        };
        let fixed = WongReece::converged(wheel, at).unwrap();
        let z = m.solve_sinkage(load, slip).unwrap().sinkage_m;
        let want = fixed.solve_sinkage(load, slip).unwrap().sinkage_m;
        assert!((z - want).abs() < 1e-12, "slip {slip}: {z} vs {want}");
    }
    // Held at λ = 1 the wheel digs in: more than four times its static sinkage.
    let z1 = m.solve_sinkage(load, 1.0).unwrap().sinkage_m;
    assert!(z1 > 4.0 * z0, "{z1} vs {z0}");
}
