//! The linearly implicit Euler step (see the module docs of [`crate::physics::rover`]) and the
//! outputs evaluated from a state.

use super::state::{JacobianCache, Pose, RoverOutputs, RoverState, WheelOutput};
use super::{
    IBETA, IOMEGA, ITHETA, IX, IZ, MAX_STEP_HALVINGS, Mat7, NUM_DOF, NUM_WHEELS, RUNAWAY_SPEED,
    Rover, SPIN_RUNAWAY_FACTOR, STEP_AMPLIFICATION_LIMIT, Vec7,
};
use crate::error::{CoreError, Result};
use crate::physics::terrain::{MAX_CONTACTS, WheelContact};

/// Why one linearly implicit step was not taken. (Plain values: a rejected step allocates
/// nothing; the message is written only for the error returned.)
#[derive(Debug, Clone, Copy)]
enum StepFailure {
    /// The step's velocity change exceeds [`STEP_AMPLIFICATION_LIMIT`] times the explicit one: the
    /// linearisation does not hold over the step (see [`Rover::integrate`]).
    Amplified,
    /// The implicit system is singular.
    Singular,
    /// Generalised speed `index` left the finite range or exceeded [`RUNAWAY_SPEED`].
    Runaway { index: usize, value: f64 },
    /// Wheel `wheel` spins at `spin` rad/s, beyond the runaway `bound`.
    Spin { wheel: usize, spin: f64, bound: f64 },
}

impl StepFailure {
    /// The [`CoreError::Diverged`] of a failure at simulated time `time_s` on a rover whose
    /// motors' no-load speed is `w0` rad/s.
    fn error(self, time_s: f64, w0: f64) -> CoreError {
        let reason = match self {
            Self::Amplified => "the step's velocity change is amplified beyond its explicit one \
                                even at the shortest split step"
                .to_string(),
            Self::Singular => "singular implicit system".to_string(),
            Self::Runaway { index, value } => format!("velocity component {index} = {value}"),
            Self::Spin { wheel, spin, bound } => format!(
                "wheel {wheel} spins at {spin:.4} rad/s, more than {SPIN_RUNAWAY_FACTOR} × (the \
                 motor's no-load speed {w0} rad/s + its axle's rolling rate + its link's rate) = \
                 {bound:.4} rad/s: the step is unstable for this configuration (a shorter \
                 control.physics_dt_s, a larger rover.wheel_spin_inertia_kg_m2 or a less \
                 cohesive soil may help)"
            ),
        };
        CoreError::Diverged { time_s, reason }
    }
}

impl Rover {
    /// One physics step of `h` seconds under the clamped torques `u`: one step of the linearly
    /// implicit Euler scheme (see the module docs), or, where that step is rejected, two of half
    /// the length each (and so on, down to h/2^[`MAX_STEP_HALVINGS`]). On success it stores the
    /// new state, its outputs and the partials used; on an error it changes nothing.
    ///
    /// A step is rejected when it diverges ([`CoreError::Diverged`]) or when its velocity change
    /// Δv exceeds [`STEP_AMPLIFICATION_LIMIT`] times the explicit one in the mass metric:
    /// ‖Δv‖_M > C ‖M⁻¹ b‖_M with b = h (Q + h K v) the step's right-hand side. Where D and K
    /// are dissipative and restoring the implicit step only shrinks the explicit one (for a
    /// linear damped oscillator by the factor m/(m + hc + h²k)); an amplified one means that the
    /// partials have a direction of growth the step cannot follow (M − hD − h²K nearly singular),
    /// e.g. a deep contact linearised inside the slip's regularisation |v_t| < v_eps, where its
    /// partials are of order W/v_eps and swing with the sign of v_t. The shorter steps re-linearise
    /// on the way: each evaluates fresh partials, whatever
    /// [`super::RoverConfig::jacobian_interval`]. At the shortest step an amplified step is taken
    /// (a divergence is still an error). The choice depends only on the state (with the partials
    /// it keeps, which are in its snapshot) and the torques, so trajectories stay deterministic. A
    /// rejected step allocates nothing.
    pub(super) fn integrate(&mut self, u: &[f64; NUM_WHEELS], h: f64) -> Result<()> {
        let w0 = self.config.motor_no_load_speed_rad_s;
        let first = match self.try_step(u, h, true, false) {
            Ok(()) => return Ok(()),
            Err(failure) => failure,
        };
        let saved = self.snapshot();
        let start_s = saved.state.time_s;
        match self.split_step(u, h, 1) {
            Ok(()) => {
                // The halves' times summed, exactly.
                self.state.time_s = start_s + h;
                self.split_steps += 1;
                Ok(())
            }
            Err(failure) => {
                self.restore(saved);
                // The whole step's own failure where it diverged; if it was only amplified,
                // the halves' (at the step's time: the state is the step's start).
                let reported = match first {
                    StepFailure::Amplified => failure,
                    diverged => diverged,
                };
                Err(reported.error(start_s, w0))
            }
        }
    }

    /// Two steps of h/2 (see [`Self::integrate`]), each split again where rejected, `depth` the
    /// halvings so far; each with fresh partials. On an error the state is left part way.
    fn split_step(
        &mut self,
        u: &[f64; NUM_WHEELS],
        h: f64,
        depth: u32,
    ) -> std::result::Result<(), StepFailure> {
        let half = 0.5 * h;
        let splittable = depth < MAX_STEP_HALVINGS;
        for _ in 0..2 {
            match self.try_step(u, half, splittable, true) {
                Ok(()) => {}
                Err(_) if splittable => self.split_step(u, half, depth + 1)?,
                Err(failure) => return Err(failure),
            }
        }
        Ok(())
    }

    /// One step of the linearly implicit Euler scheme (see the module docs) from the current
    /// state under the clamped torques `u`; with `check`, refused if amplified (see
    /// [`Self::integrate`]); with `fresh`, never reusing stored partials. On success it stores
    /// the new state, its outputs and the partials used, on an error it changes nothing. (It
    /// writes them in place at the end rather than returning them: they are ≈ 1.8 KB, and their
    /// copies cost a few per cent of a step.)
    fn try_step(
        &mut self,
        u: &[f64; NUM_WHEELS],
        h: f64,
        check: bool,
        fresh: bool,
    ) -> std::result::Result<(), StepFailure> {
        let s = &self.state;
        let v = Vec7::from_column_slice(&s.velocity);
        let kin = self.kinematics(&s.pose, &v);
        let evaluate = || {
            let mut d = Mat7::zeros();
            let mut k = Mat7::zeros();
            let (q, outputs, stiffness, contacts, marks) =
                self.forces(&kin, &s.pose, &v, u, Some((&mut d, &mut k)), None);
            let cache = JacobianCache {
                damping: d,
                stiffness: k,
                normal_stiffness: stiffness,
                contacts,
                age: 1,
            };
            (q, outputs, cache, marks)
        };
        // The last evaluation's partials while they may be reused and its contacts still hold,
        // else fresh ones (stored at the end, on success; a reuse only ages the stored ones).
        let mut reused = None;
        if let Some(c) = self
            .jacobian
            .as_ref()
            .filter(|c| !fresh && c.age < self.config.jacobian_interval)
        {
            let (q, outputs, _, contacts, marks) =
                self.forces(&kin, &s.pose, &v, u, None, Some(&c.normal_stiffness));
            if contacts.matches(&c.contacts) {
                reused = Some((q, outputs, c, marks));
            }
        }
        let mut fresh_cache = None;
        let (q, wheel_outputs, cache, marks) = match reused {
            Some(r) => r,
            None => {
                let (q, outputs, cache, marks) = evaluate();
                (q, outputs, &*fresh_cache.insert(cache), marks)
            }
        };
        let (d, k) = (&cache.damping, &cache.stiffness);
        let mass = self.mass_matrix(&kin);
        let mut system = mass - h * d - (h * h) * k;
        let mut rhs = h * (q + h * (k * v));
        let explicit_rhs = rhs;
        for i in 0..NUM_WHEELS {
            if self.brakes[i] {
                let row = IOMEGA + i;
                system.row_mut(row).fill(0.0);
                system[(row, row)] = 1.0;
                rhs[row] = -v[row];
            }
        }
        let dv = system.lu().solve(&rhs).ok_or(StepFailure::Singular)?;
        let v_new = v + dv;
        if let Some(i) = v_new
            .iter()
            .position(|x| !x.is_finite() || x.abs() > RUNAWAY_SPEED)
        {
            return Err(StepFailure::Runaway {
                index: i,
                value: v_new[i],
            });
        }
        if check {
            // ‖Δv‖_M against ‖M⁻¹ b‖_M (b^T M⁻¹ b = ‖M⁻¹ b‖²_M), a locked wheel's row left out
            // of both (its Δv is −ω, not a response to forces).
            let mut free_dv = dv;
            let mut free_rhs = explicit_rhs;
            for i in 0..NUM_WHEELS {
                if self.brakes[i] {
                    free_dv[IOMEGA + i] = 0.0;
                    free_rhs[IOMEGA + i] = 0.0;
                }
            }
            // By Cauchy–Schwarz in the M metric b^T M⁻¹ b ≥ (Δv^T b)²/‖Δv‖²_M, so a step with
            // ‖Δv‖²_M ≤ C |Δv^T b| passes without the factorisation (nearly every step: a
            // dissipative step has ‖Δv‖²_M ≤ Δv^T b).
            let step_sq = free_dv.dot(&(mass * free_dv));
            if step_sq > STEP_AMPLIFICATION_LIMIT * free_dv.dot(&free_rhs).abs() {
                let explicit_sq = mass
                    .cholesky()
                    .map_or(f64::INFINITY, |m| free_rhs.dot(&m.solve(&free_rhs)));
                if step_sq > STEP_AMPLIFICATION_LIMIT * STEP_AMPLIFICATION_LIMIT * explicit_sq {
                    return Err(StepFailure::Amplified);
                }
            }
        }
        // No motor spins a wheel beyond its no-load speed ω0, and the soil rolls it at most at the
        // speed of its axle over the ground (plus the turning of the link that carries it); a
        // wheel spinning SPIN_RUNAWAY_FACTOR times faster than both is the integrator making
        // energy (wheels chattering, then flinging the rover), not a motion of the rover.
        let w0 = self.config.motor_no_load_speed_rad_s;
        let r = self.config.wheel.radius_m;
        for (i, axle) in kin.axles.iter().enumerate() {
            let link_rate = if i == 0 {
                v_new[ITHETA]
            } else {
                v_new[ITHETA] + v_new[IBETA]
            };
            let spin = v_new[IOMEGA + i];
            let bound =
                SPIN_RUNAWAY_FACTOR * (w0 + axle.velocity(&v_new).norm() / r + link_rate.abs());
            if spin.abs() > bound {
                return Err(StepFailure::Spin {
                    wheel: i,
                    spin,
                    bound,
                });
            }
        }
        let pose = Pose {
            x_m: s.pose.x_m + h * v_new[IX],
            z_m: s.pose.z_m + h * v_new[IZ],
            pitch_rad: s.pose.pitch_rad + h * v_new[ITHETA],
            bogie_rad: s.pose.bogie_rad + h * v_new[IBETA],
        };
        let mut energy = s.energy;
        for i in 0..NUM_WHEELS {
            let power = u[i] * v_new[IOMEGA + i];
            energy.positive_j += h * power.max(0.0);
            energy.absolute_j += h * power.abs();
            energy.net_j += h * power;
        }
        let mut velocity = [0.0; NUM_DOF];
        velocity.copy_from_slice(v_new.as_slice());
        let state = RoverState {
            pose,
            velocity,
            time_s: s.time_s + h,
            energy,
        };
        self.outputs = self.body_outputs(&state, wheel_outputs);
        self.state = state;
        match (fresh_cache, &mut self.jacobian) {
            (Some(fresh), jacobian) => *jacobian = Some(fresh),
            (None, Some(reused)) => reused.age += 1,
            // Only stored partials are reused: there is nothing to age.
            (None, None) => {}
        }
        if let Some(ruts) = self.ruts.as_mut() {
            // Where each wheel's contact points came from in the step: back along the axle's way.
            let mut back = [0.0; NUM_WHEELS];
            for (b, axle) in back.iter_mut().zip(&kin.axles) {
                *b = -h * axle.velocity(&v).x;
            }
            // The window follows the front axle where the step began (its kinematics are at
            // hand; the lag of one step's travel is inside the window's margin ahead).
            ruts.follow(kin.axles[0].pos_w.x, r);
            ruts.record(&marks, &back, r);
        }
        if let Some(memory) = self.memory.as_mut() {
            // What each wheel's deepest soil contact did in the step.
            for (m, mark) in memory.iter_mut().zip(marks.soil) {
                m.update(mark, h, r);
            }
        }
        Ok(())
    }

    /// With ruts, records every soil contact of the current pose in them (see [`super::ruts`]):
    /// the holes of a rover placed at rest (its reset has placed their window).
    pub(super) fn mark_ruts(&mut self) {
        let r = self.config.wheel.radius_m;
        let axles = self.axle_positions_at(&self.state.pose);
        let Some(ruts) = self.ruts.as_mut() else {
            return;
        };
        for axle in axles {
            let mut contacts = [WheelContact::default(); MAX_CONTACTS];
            let n = self
                .terrain
                .wheel_contacts(axle[0], axle[1], r, &mut contacts);
            for c in &contacts[..n] {
                ruts.mark(c.point_w[0], 0.0, c.penetration_m, r);
            }
        }
    }

    pub(super) fn body_outputs(
        &self,
        state: &RoverState,
        wheels: [WheelOutput; NUM_WHEELS],
    ) -> RoverOutputs {
        let v = &state.velocity;
        let pitch = state.pose.pitch_rad;
        RoverOutputs {
            wheels,
            body_speed_m_s: v[IX] * pitch.cos() + v[IZ] * pitch.sin(),
            body_velocity_w: [v[IX], v[IZ]],
            pitch_rad: pitch,
            pitch_rate_rad_s: v[ITHETA],
            bogie_rad: state.pose.bogie_rad,
        }
    }

    /// Outputs at the current state with zero torque (used after a reset or a state change).
    pub(super) fn evaluate_outputs(&self) -> RoverOutputs {
        self.evaluate_outputs_with(&[0.0; NUM_WHEELS])
    }

    pub(super) fn evaluate_outputs_with(&self, u: &[f64; NUM_WHEELS]) -> RoverOutputs {
        let v = Vec7::from_column_slice(&self.state.velocity);
        let kin = self.kinematics(&self.state.pose, &v);
        // With the last step's stiffnesses while its contact sets still hold (they only set the
        // contact damping); if a wheel's contacts have changed, evaluate them.
        let known = self.jacobian.map(|c| c.normal_stiffness);
        let (_, mut wheels, _, contacts, _) =
            self.forces(&kin, &self.state.pose, &v, u, None, known.as_ref());
        if let Some(c) = self.jacobian
            && !contacts.matches(&c.contacts)
        {
            wheels = self.forces(&kin, &self.state.pose, &v, u, None, None).1;
        }
        self.body_outputs(&self.state, wheels)
    }

    /// Re-evaluates the outputs at the current state (one force evaluation, no partials), keeping
    /// the last step's motor torques, so every output describes the same instant. The env calls
    /// it once per env step, after the substeps.
    pub fn refresh_outputs(&mut self) {
        let u = self.outputs.wheels.map(|w| w.motor_torque_nm);
        self.outputs = self.evaluate_outputs_with(&u);
    }
}
