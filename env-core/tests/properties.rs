//! Property tests of the Wong–Reece model over the operating box of issue 2: sinkage 0–0.5 r,
//! slip −0.9–0.99, both soil presets (with and without rear rebound), radii and widths 0.05–0.5 m.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::soil::SoilParams;
use bekker_env_core::{SoilPreset, Wheel, WongReece};
use proptest::prelude::*;

fn soil() -> impl Strategy<Value = SoilParams> {
    (
        prop::sample::select(SoilPreset::ALL.to_vec()),
        prop::bool::ANY,
    )
        .prop_map(|(p, rebound)| {
            let mut s = p.params();
            s.rebound_ratio = if rebound { 0.9 } else { 0.0 };
            s
        })
}

fn wheel() -> impl Strategy<Value = Wheel> {
    (0.05f64..=0.5, 0.05f64..=0.5).prop_map(|(radius_m, width_m)| Wheel { radius_m, width_m })
}

fn model() -> impl Strategy<Value = WongReece> {
    (wheel(), soil()).prop_map(|(w, s)| WongReece::fast(w, s).unwrap())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn every_output_is_finite(m in model(), z_frac in 0.0f64..=0.5, slip in -0.9f64..=0.99) {
        let f = m.forces(z_frac * m.wheel().radius_m, slip).unwrap();
        for v in [f.normal_force_n, f.drawbar_pull_n, f.soil_torque_nm, f.entry_angle_rad,
                  f.exit_angle_rad, f.peak_stress_angle_rad] {
            prop_assert!(v.is_finite(), "{f:?}");
        }
    }

    #[test]
    fn normal_force_increases_with_sinkage(
        m in model(), z1 in 0.0f64..=0.5, z2 in 0.0f64..=0.5, slip in -0.9f64..=0.99,
    ) {
        prop_assume!((z1 - z2).abs() > 1e-6);
        let (lo, hi) = (z1.min(z2), z1.max(z2));
        let r = m.wheel().radius_m;
        let w_lo = m.forces(lo * r, slip).unwrap().normal_force_n;
        let w_hi = m.forces(hi * r, slip).unwrap().normal_force_n;
        prop_assert!(w_hi > w_lo, "W({lo} r) = {w_lo} >= W({hi} r) = {w_hi} at slip {slip}");
    }

    /// For a fixed load the sinkage is solved at two driving slips; DP and torque must not
    /// decrease. Loads here sink the wheel at most 5% of r at zero slip (the rover's wheels carry
    /// 32 N at about 7% of r): for deeper contacts see `drawbar_pull_peaks_below_full_slip_...`.
    #[test]
    fn drawbar_pull_and_torque_increase_with_driving_slip_at_fixed_load(
        m in model(), z0_frac in 0.001f64..=0.05, s1 in 0.0f64..=0.99, s2 in 0.0f64..=0.99,
    ) {
        check_increasing_at_fixed_load(&m, z0_frac, s1, s2)?;
    }

    /// Deeper contacts (up to 25% of r at zero slip) over the lower slips, 0 to 0.25. (Not to
    /// 30%: there a 0.5 m wheel's DP–slip curve already peaks near λ = 0.20, the model's own peak
    /// of `drawbar_pull_peaks_below_full_slip_for_long_contacts`. A scan of solve_sinkage over
    /// r, b ∈ [0.05, 0.5] m × both soil presets with and without rebound, slips in steps of
    /// 0.0025: DP and T first stop rising at λ ≈ 0.27 for z₀ ≤ 0.25 r, at λ ≈ 0.20 for 0.3 r.)
    #[test]
    fn drawbar_pull_and_torque_increase_with_low_driving_slip_at_deep_sinkage(
        m in model(), z0_frac in 0.05f64..=0.25, s1 in 0.0f64..=0.25, s2 in 0.0f64..=0.25,
    ) {
        check_increasing_at_fixed_load(&m, z0_frac, s1, s2)?;
    }

    /// Braking gives a negative torque (and drawbar pull) once the slip is below −z/r: then
    /// ρ cos θ1 ≥ 1, so dj/dθ = r(ρ cos θ − 1) ≥ 0 over the contact and j ≤ 0 everywhere (j(θ1) = 0).
    /// Between −z/r and 0 part of the contact still shears forwards; the free-rolling (zero-torque)
    /// slip of a Wong–Reece wheel is negative, not zero.
    #[test]
    fn braking_beyond_minus_z_over_r_gives_negative_torque_and_pull(
        m in model(), z_frac in 0.001f64..=0.5, t in 0.0f64..=1.0,
    ) {
        let slip = -z_frac - t * (0.9 - z_frac).max(0.0);
        prop_assume!(slip >= -0.9);
        let f = m.forces(z_frac * m.wheel().radius_m, slip).unwrap();
        prop_assert!(f.soil_torque_nm < 0.0, "{f:?} at slip {slip}");
        prop_assert!(f.drawbar_pull_n < 0.0, "{f:?} at slip {slip}");
    }
}

/// The load that sinks the wheel `z0_frac · r` at zero slip, solved at slips `s1` and `s2`.
fn check_increasing_at_fixed_load(
    m: &WongReece,
    z0_frac: f64,
    s1: f64,
    s2: f64,
) -> Result<(), TestCaseError> {
    prop_assume!((s1 - s2).abs() > 1e-4);
    let (lo, hi) = (s1.min(s2), s1.max(s2));
    let load = m
        .forces(z0_frac * m.wheel().radius_m, 0.0)
        .unwrap()
        .normal_force_n;
    let a = m.solve_sinkage(load, lo).unwrap().forces;
    let b = m.solve_sinkage(load, hi).unwrap().forces;
    prop_assert!(
        b.drawbar_pull_n > a.drawbar_pull_n,
        "DP {a:?} at {lo} vs {b:?} at {hi}"
    );
    prop_assert!(
        b.soil_torque_nm > a.soil_torque_nm,
        "T {a:?} at {lo} vs {b:?} at {hi}"
    );
    Ok(())
}

/// Where DP stops growing with slip. Once the contact is long against K (here r = 0.5 m sunk 30% of
/// r, contact ≈ 0.6 m vs K = 0.018 m) the shear is fully mobilised at low slip, and more slip only
/// moves the peak-stress angle θm = (a0 + a1 λ) θ1 forward, which deepens the rut that carries the
/// same load and adds compaction resistance: the Wong–Reece DP–slip curve peaks (measured with
/// `cargo run --release --example monotone_scan`: at λ ≈ 0.3 for this case, at λ ≈ 0.87 for the
/// default 0.15 m wheel sunk 30% of r). This is the model, not a numerical artefact; the
/// converged quadrature shows it too.
#[test]
fn drawbar_pull_peaks_below_full_slip_for_long_contacts() {
    let wheel = Wheel {
        radius_m: 0.5,
        width_m: 0.15,
    };
    let soil = SoilPreset::LunarNominal.params();
    for m in [
        WongReece::fast(wheel, soil).unwrap(),
        WongReece::converged(wheel, soil).unwrap(),
    ] {
        let load = m.forces(0.3 * 0.5, 0.0).unwrap().normal_force_n;
        let dp = |s: f64| m.solve_sinkage(load, s).unwrap().forces.drawbar_pull_n;
        assert!(dp(0.3) > dp(0.1), "rising part");
        assert!(
            dp(0.9) < dp(0.3),
            "falling part: {} vs {}",
            dp(0.9),
            dp(0.3)
        );
    }
}

#[test]
fn free_rolling_slip_is_negative_but_torque_is_positive_at_zero_slip() {
    // At λ = 0, j(θ) = r[(θ1 − θ) − (sin θ1 − sin θ)] ≥ 0, so T(0) > 0: a towed wheel brakes.
    let m = WongReece::converged(Wheel::default(), SoilParams::default()).unwrap();
    let z = 0.01;
    assert!(m.forces(z, 0.0).unwrap().soil_torque_nm > 0.0);
    assert!(m.forces(z, -z / 0.15).unwrap().soil_torque_nm < 0.0);
}
