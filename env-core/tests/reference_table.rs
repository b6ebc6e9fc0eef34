//! the reference table of docs/simulator.md: an independent Wong–Reece integration (θ2 = 0, the paper's soil with
//! K = 0.018 m, a0 = 0.40, a1 = 0.15; wheel r = b = 0.1 m; W = 32 N, sinkage solved from W).
//! Both the converged quadrature and the simulator's fast path must reproduce it within 0.5%.

#![allow(clippy::unwrap_used, clippy::expect_used)] // a failing test panics

use bekker_env_core::{SoilPreset, Wheel, WongReece};

/// (slip, sinkage mm, DP N, torque N·m), copied from docs/physics.md, “Wheel–soil model (Wong–Reece)”.
const TABLE: [(f64, f64, f64, f64); 6] = [
    (0.1, 14.92, -2.892, 0.555),
    (0.2, 14.96, -0.731, 0.774),
    (0.3, 15.03, 1.003, 0.952),
    (0.4, 15.13, 2.400, 1.098),
    (0.5, 15.25, 3.530, 1.219),
    (0.6, 15.40, 4.443, 1.319),
];

fn check(model: &WongReece) {
    for (slip, z_mm, dp, torque) in TABLE {
        let sol = model.solve_sinkage(32.0, slip).unwrap();
        let rel = |got: f64, want: f64| ((got - want) / want).abs();
        let z = sol.sinkage_m * 1e3;
        assert!(
            rel(z, z_mm) < 0.005,
            "slip {slip}: sinkage {z} mm vs {z_mm}"
        );
        let got_dp = sol.forces.drawbar_pull_n;
        assert!(rel(got_dp, dp) < 0.005, "slip {slip}: DP {got_dp} vs {dp}");
        let got_t = sol.forces.soil_torque_nm;
        assert!(
            rel(got_t, torque) < 0.005,
            "slip {slip}: torque {got_t} vs {torque}"
        );
        assert!((sol.forces.normal_force_n - 32.0).abs() < 1e-9);
    }
}

fn wheel() -> Wheel {
    Wheel {
        radius_m: 0.1,
        width_m: 0.1,
    }
}

#[test]
fn converged_quadrature_reproduces_the_spec_table() {
    check(&WongReece::converged(wheel(), SoilPreset::LunarNominal.params()).unwrap());
}

#[test]
fn fast_path_reproduces_the_spec_table() {
    check(&WongReece::fast(wheel(), SoilPreset::LunarNominal.params()).unwrap());
}
