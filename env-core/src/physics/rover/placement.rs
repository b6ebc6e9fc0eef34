//! Placing the rover at rest on the terrain: each wheel sunk by the static sinkage (Newton on
//! z, θ, β, with a robust restart on steep ground).

use nalgebra::{SMatrix, SVector};

use super::state::{Pose, RoverState};
use super::{NUM_WHEELS, Rover, RutTrail, SoilMemories};
use crate::error::{CoreError, Result};
use crate::physics::terrain::{MAX_CONTACTS, WheelContact};

impl Rover {
    /// Places the rover at rest with its rocker pivot at x = `x0_m`, each wheel sunk by the static
    /// sinkage of a third of the side's weight into the terrain under it, or pressed into a rigid
    /// obstacle by that weight over the rock's stiffness (Newton on z, θ, β).
    /// Time and energy restart from zero.
    ///
    /// The solve starts level at the pivot's height above the ground under it. Where that fails
    /// (on an incline of more than about 15°, the level rover has a wheel centre inside the
    /// ground, whose penetration is then flat in the pose), it starts again pitched along the
    /// terrain between the front and rear axles and lifted until no wheel centre is inside the
    /// ground, with damped Newton steps and a residual that goes on growing below the surface;
    /// so the whole rover on a 60° incline is placed too. A non-finite or out-of-range `x0_m` is
    /// an input error; a terrain on which no rest pose is found is a config error naming
    /// `start_x_m`, the scenario field the env places the rover with.
    pub fn reset(&mut self, x0_m: f64) -> Result<()> {
        let limit = crate::physics::terrain::COORDINATE_LIMIT_M;
        if !(x0_m.is_finite() && x0_m.abs() <= limit) {
            return Err(CoreError::input(
                "x0",
                format!("{x0_m} m must be finite and within ±{limit} m"),
            ));
        }
        let level = Pose {
            x_m: x0_m,
            z_m: self.terrain.height(x0_m) + self.config.rocker_pivot_height_m
                - self.static_sinkage_m,
            pitch_rad: 0.0,
            bogie_rad: 0.0,
        };
        let pose = match self.solve_placement(level, false) {
            Ok(pose) => pose,
            Err(first) => {
                let cfg = &self.config;
                let (x_front, x_rear) = (x0_m + cfg.front_axle_x_m, x0_m + cfg.rear_axle_x_m);
                let mut along = Pose {
                    pitch_rad: ((self.terrain.height(x_front) - self.terrain.height(x_rear))
                        / (x_front - x_rear))
                        .atan(),
                    z_m: 0.0,
                    ..level
                };
                // Lift until every axle is at least r − sinkage above the ground under it.
                let gap = cfg.wheel.radius_m - self.static_sinkage_m;
                along.z_m = self
                    .axle_positions_at(&along)
                    .iter()
                    .map(|a| self.terrain.height(a[0]) + gap - a[1])
                    .fold(f64::NEG_INFINITY, f64::max);
                self.solve_placement(along, true).map_err(|second| {
                    CoreError::config(
                        "start_x_m",
                        format!(
                            "cannot place the rover at rest at x = {x0_m} m on this terrain: \
                             {first} from level, {second} from along the terrain"
                        ),
                    )
                })?
            }
        };
        self.state = RoverState {
            pose,
            ..RoverState::default()
        };
        self.jacobian = None;
        // Virgin soil: the rut starts anew with the episode.
        self.ruts = self.config.ruts.then(|| {
            let mut trail = RutTrail::default();
            trail.clear(
                self.axle_positions_at(&pose)[0][0],
                self.config.wheel.radius_m,
            );
            trail
        });
        self.mark_ruts();
        // And the soil under the wheels has no memory of being pressed (slip-sinkage).
        self.memory = self.has_memory().then(SoilMemories::default);
        self.outputs = self.evaluate_outputs();
        Ok(())
    }

    /// Newton on (z, θ, β) from `pose` for the rest pose of [`Self::reset`]. The residual is each
    /// axle's penetration minus the static sinkage (along the terrain normal; with no contact the
    /// gap is measured vertically). `robust` continues the residual below the surface (a centre
    /// inside the ground counts its depth beyond r instead of a flat r) and damps the steps to
    /// half a radius and 0.2 rad, so that a wheel cannot jump across an edge of the profile;
    /// without it the iteration is the original one, whose results the paper runs were measured
    /// with, bit for bit.
    pub(super) fn solve_placement(
        &self,
        mut pose: Pose,
        robust: bool,
    ) -> std::result::Result<Pose, String> {
        let r = self.config.wheel.radius_m;
        let rock_rest_m = self.config.side_mass_kg() * self.config.gravity_m_s2
            / NUM_WHEELS as f64
            / self.terrain.rock().stiffness_n_m;
        let residual = |p: &Pose| -> [f64; 3] {
            let axles = self.axle_positions_at(p);
            let mut out = [0.0; 3];
            for (o, a) in out.iter_mut().zip(axles) {
                let mut contacts = [WheelContact::default(); MAX_CONTACTS];
                let n = self.terrain.wheel_contacts(a[0], a[1], r, &mut contacts);
                let below = self.terrain.height(a[0]) - a[1];
                let pen = if robust && below > 0.0 {
                    r + below
                } else if n > 0 {
                    contacts[0].penetration_m
                } else {
                    r - (a[1] - self.terrain.height(a[0]))
                };
                *o = pen - self.static_sinkage_m;
                // On a rigid obstacle the wheel rests at the rock's static penetration instead:
                // whichever of the two contacts holds it up first.
                if self.terrain.bedrock().is_some() {
                    let n_rock = self.terrain.rock_contacts(a[0], a[1], r, &mut contacts);
                    if n_rock > 0 {
                        *o = o.max(contacts[0].penetration_m - rock_rest_m);
                    }
                }
            }
            out
        };
        for _ in 0..if robust { 100 } else { 50 } {
            let f0 = residual(&pose);
            if f0.iter().all(|v| v.abs() < 1e-10) {
                break;
            }
            let h = 1e-7;
            let mut jac = SMatrix::<f64, 3, 3>::zeros();
            for k in 0..3 {
                let mut p = pose;
                match k {
                    0 => p.z_m += h,
                    1 => p.pitch_rad += h,
                    _ => p.bogie_rad += h,
                }
                let f1 = residual(&p);
                for i in 0..3 {
                    jac[(i, k)] = (f1[i] - f0[i]) / h;
                }
            }
            let rhs = SVector::<f64, 3>::from_column_slice(&f0);
            let Some(step) = jac.lu().solve(&rhs) else {
                return Err("singular placement".into());
            };
            let scale = if robust {
                (0.5 * r / step[0].abs())
                    .min(0.2 / step[1].abs())
                    .min(0.2 / step[2].abs())
                    .min(1.0)
            } else {
                1.0
            };
            pose.z_m -= scale * step[0];
            pose.pitch_rad -= scale * step[1];
            pose.bogie_rad -= scale * step[2];
        }
        let res = residual(&pose);
        if !res.iter().all(|v| v.abs() < 1e-6) || !pose.z_m.is_finite() {
            return Err(format!("no rest pose (residual {res:?} m)"));
        }
        Ok(pose)
    }
}
