//! Scans where the drawbar pull and torque at a fixed load stop growing with slip (see the
//! `drawbar_pull_peaks_below_full_slip_for_long_contacts` test).
use bekker_env_core::{SoilPreset, Wheel, WongReece};
fn main() -> Result<(), bekker_env_core::CoreError> {
    for preset in SoilPreset::ALL {
        for &r in &[0.05, 0.1, 0.15, 0.3, 0.5] {
            for &b in &[0.05, 0.15, 0.5] {
                let m = WongReece::fast(
                    Wheel {
                        radius_m: r,
                        width_m: b,
                    },
                    preset.params(),
                )?;
                for &zf in &[0.02, 0.05, 0.1, 0.2, 0.3] {
                    let load = m.forces(zf * r, 0.0)?.normal_force_n;
                    let mut prev = (f64::NEG_INFINITY, f64::NEG_INFINITY);
                    let mut first_dp_drop = None;
                    let mut first_t_drop = None;
                    for i in 0..=99 {
                        let s = i as f64 / 100.0;
                        let f = m.solve_sinkage(load, s)?.forces;
                        if f.drawbar_pull_n < prev.0 && first_dp_drop.is_none() {
                            first_dp_drop = Some(s);
                        }
                        if f.soil_torque_nm < prev.1 && first_t_drop.is_none() {
                            first_t_drop = Some(s);
                        }
                        prev = (f.drawbar_pull_n, f.soil_torque_nm);
                    }
                    if first_dp_drop.is_some() || first_t_drop.is_some() {
                        println!(
                            "{} r={r} b={b} z0/r={zf} load={load:.1}: DP drops at {first_dp_drop:?}, T drops at {first_t_drop:?}",
                            preset.name()
                        );
                    }
                }
            }
        }
    }
    Ok(())
}
