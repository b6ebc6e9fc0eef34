//! Worst error of N-point quadrature against the converged rule over the operating box (used to
//! pick `FAST_POINTS`; see `tests/fast_path.rs`). Errors of DP and T are
//! scaled by their gross integrals, since both cross zero.
use bekker_env_core::quadrature::GaussLegendre;
use bekker_env_core::{SoilPreset, Wheel, WongReece};
fn main() -> Result<(), bekker_env_core::CoreError> {
    let fine = GaussLegendre::new(1024)?;
    for n in [4usize, 6, 8, 10, 12, 16, 24] {
        let mut worst = [0.0f64; 3];
        let mut at = [(0.0, 0.0, 0.0, 0.0); 3];
        for preset in SoilPreset::ALL {
            for &r in &[0.05, 0.15, 0.5] {
                for &b in &[0.05, 0.5] {
                    for &kappa in &[0.0, 0.9] {
                        let mut soil = preset.params();
                        soil.rebound_ratio = kappa;
                        let w = Wheel {
                            radius_m: r,
                            width_m: b,
                        };
                        let fast = WongReece::new(w, soil, n)?;
                        let conv = WongReece::converged(w, soil)?;
                        for iz in 1..=10 {
                            let z = 0.5 * r * iz as f64 / 10.0;
                            for is in 0..=40 {
                                let s = -0.9 + 1.89 * is as f64 / 40.0;
                                let f = fast.forces(z, s)?;
                                let c = conv.forces(z, s)?;
                                let (t2, t1) = (c.exit_angle_rad, c.entry_angle_rad);
                                let gross_dp = r
                                    * b
                                    * fine.integrate(t2, t1, |t| {
                                        let (sg, tau) =
                                            conv.stresses(z, s, t).unwrap_or((f64::NAN, f64::NAN));
                                        (tau * t.cos()).abs() + (sg * t.sin()).abs()
                                    });
                                let gross_t = r
                                    * r
                                    * b
                                    * fine.integrate(t2, t1, |t| {
                                        conv.stresses(z, s, t).map_or(f64::NAN, |st| st.1.abs())
                                    });
                                let e = [
                                    ((f.normal_force_n - c.normal_force_n) / c.normal_force_n)
                                        .abs(),
                                    ((f.drawbar_pull_n - c.drawbar_pull_n) / gross_dp).abs(),
                                    ((f.soil_torque_nm - c.soil_torque_nm) / gross_t).abs(),
                                ];
                                for k in 0..3 {
                                    if e[k] > worst[k] {
                                        worst[k] = e[k];
                                        at[k] = (r, z / r, s, kappa);
                                    }
                                }
                            }
                        }
                    }
                }
            }
        }
        println!(
            "n={n}: W {:.2e} {:?} DP {:.2e} {:?} T {:.2e} {:?}",
            worst[0], at[0], worst[1], at[1], worst[2], at[2]
        );
    }
    Ok(())
}
