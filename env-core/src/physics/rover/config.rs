//! The rover's configuration: geometry, masses, motors and contact options, their defaults and
//! their checks (the physics step's stability bounds among them).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::NUM_WHEELS;
use super::ruts::max_rut_wheelbase_m;
use crate::error::{CoreError, Result, check_range};
use crate::physics::terramechanics::{FAST_POINTS, WongReece};
use crate::physics::wheel::Wheel;

// Named only by the docs' links.
#[cfg(doc)]
use super::Rover;

/// Geometry, masses and contact options of one side of the rover (`docs/physics.md`). Positions
/// are given for the rover at rest on flat ground, with x from the rocker pivot and heights above
/// the ground.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RoverConfig {
    /// Gravitational acceleration, m/s². Default 1.62 (Moon). Allowed [0.1, 30] (Ceres' 0.28 to
    /// beyond Jupiter's 24.8; below 0.1 the static sinkage and the loads vanish).
    pub gravity_m_s2: f64,
    /// Wheel radius and width. Default r = b = 0.15 m.
    pub wheel: Wheel,
    /// Mass of each wheel, kg (at its axle). Default 4. Allowed [0.01, 1e4] (every mass: a
    /// massless point would make the mass matrix singular).
    pub wheel_mass_kg: f64,
    /// Spin inertia of each wheel including reflected gear and rotor inertia, kg·m². Default 0.05.
    /// Allowed [1e-5, 1e4], and large enough for the physics step h: h ≤ 2 Iw ω0/T_s (the motor
    /// envelope's stability) and a spin change of at most 1 rad/s per step from the soil's grip
    /// ([`RoverConfig::check_spin_stability`]).
    pub wheel_spin_inertia_kg_m2: f64,
    /// Mass of the main body on this side, kg. Default 40. Allowed [0.01, 1e4].
    pub body_mass_kg: f64,
    /// Pitch inertia of the main body about its centre of mass, kg·m². Default 3.6 (a uniform
    /// 1.0 m × 0.3 m box of 40 kg). Allowed [1e-4, 1e4] (every pitch inertia).
    pub body_pitch_inertia_kg_m2: f64,
    /// Body centre of mass, x from the rocker pivot, m. Default 0.0 (above the middle wheel).
    /// Allowed [−10, 10].
    pub body_com_x_m: f64,
    /// Body centre of mass height above flat ground, m. Default 0.50. Allowed (0, 10].
    pub body_com_height_m: f64,
    /// Rocker mass, kg; its centre of mass is midway between the rocker pivot and the front axle.
    /// Default 4. Allowed [0.01, 1e4].
    pub rocker_mass_kg: f64,
    /// Rocker pitch inertia about its centre of mass, kg·m². Default 0.12. Allowed [1e-4, 1e4].
    pub rocker_pitch_inertia_kg_m2: f64,
    /// Bogie mass, kg; its centre of mass is at the bogie pivot. Default 4. Allowed [0.01, 1e4].
    pub bogie_mass_kg: f64,
    /// Bogie pitch inertia about its pivot, kg·m². Default 0.083. Allowed [1e-4, 1e4].
    pub bogie_pitch_inertia_kg_m2: f64,
    /// Front axle x from the rocker pivot, m. Default +0.50. Allowed [−10, 10], with front >
    /// middle > rear.
    pub front_axle_x_m: f64,
    /// Middle axle x from the rocker pivot, m. Default 0.00. Allowed [−10, 10].
    pub middle_axle_x_m: f64,
    /// Rear axle x from the rocker pivot, m. Default −0.50. Allowed [−10, 10]. The bogie pivot is
    /// midway between the middle and rear axles.
    pub rear_axle_x_m: f64,
    /// Rocker pivot height above flat ground, m. Default 0.45. Allowed (r, 10], r the wheel
    /// radius.
    pub rocker_pivot_height_m: f64,
    /// Bogie pivot height above flat ground, m. Default 0.30. Allowed (r, 10], r the wheel
    /// radius.
    pub bogie_pivot_height_m: f64,
    /// Motor torque limit per wheel (the stall torque), N·m. Default 5. Allowed [0.01, 1e4]
    /// (below 0.01 N·m the torque is lost in the soil's rolling resistance of any wheel here; the
    /// observation scales torques by it).
    pub motor_torque_limit_nm: f64,
    /// Motor no-load speed, rad/s of wheel spin: the torque available in the direction of spin
    /// falls linearly from the stall torque at rest to zero here (a voltage-limited DC motor), so
    /// a wheel that loses traction cannot spin up without bound. Default 5 (a rim speed of
    /// 0.75 m/s, 13× the paper's 0.056 m/s). Allowed [0.1, 1000].
    pub motor_no_load_speed_rad_s: f64,
    /// Bogie joint limit |β| relative to the rocker, degrees. Default 40. Allowed (0, 90). Beyond
    /// it a stiff, damped end stop acts.
    pub bogie_angle_limit_deg: f64,
    /// Damping ratio ζ of the wheel–soil normal contact, dimensionless. Default 1.0 (critical).
    /// Allowed [0, 10].
    pub contact_damping_ratio: f64,
    /// v_eps of the slip regularisation and the forward/backward contact blend, m/s. Default 0.001
    /// (2% of the paper's 0.056 m/s). Allowed [1e-6, 1].
    pub slip_velocity_epsilon_m_s: f64,
    /// Gauss–Legendre points per contact segment of the wheel–soil model (on each side of the
    /// peak-stress angle). Default 8. Allowed [2, 64].
    pub quadrature_points: usize,
    /// Physics steps between re-evaluations of the stiff partials D = ∂Q/∂v, K = ∂Q/∂q and of the
    /// contact stiffness ∂W/∂z (dimensionless). Default 1 ([`JACOBIAN_INTERVAL_DEFAULT`]): the
    /// exact linearly implicit scheme, the partials fresh at every step (they come out of the same
    /// quadrature pass as the forces, at about 2.3× the cost of a force-only pass). Allowed
    /// [1, 100]. With a larger interval the linearly implicit step reuses them in between (a W-method: still first order, still implicit in the stiff directions); they are
    /// re-evaluated at once whenever a wheel's contact regions change (count, soil, or a normal
    /// tilting by more than about 3°). The contact damping coefficient 2ζ√(k m_eff) reuses the
    /// stiffness k = ∂W/∂z of the same evaluation, so it too is up to that many steps old.
    pub jacobian_interval: usize,
    /// Ruts and multipass (docs/physics.md, “Ruts and multipass”): each wheel leaves a rut as
    /// deep as it sank, and the wheels that follow in it reload the compacted soil elastically
    /// and do not pay its compaction resistance again. The rut is reset with the episode and kept
    /// in the saved state. Default false (every wheel meets virgin soil). Allowed: `true` with a
    /// wheelbase (front to rear axle) of at most 5.02 m − 2r, r the wheel radius (4.72 m for the
    /// default wheels: the length of track the rut holds), `false`.
    #[serde(skip_serializing_if = "is_false")]
    #[schemars(extend("default" = false))]
    pub ruts: bool,
}

// Without ruts the config serialises as it did before they existed.
fn is_false(value: &bool) -> bool {
    !*value
}

impl Default for RoverConfig {
    fn default() -> Self {
        Self {
            gravity_m_s2: 1.62,
            wheel: Wheel::default(),
            wheel_mass_kg: 4.0,
            wheel_spin_inertia_kg_m2: 0.05,
            body_mass_kg: 40.0,
            body_pitch_inertia_kg_m2: 3.6,
            body_com_x_m: 0.0,
            body_com_height_m: 0.50,
            rocker_mass_kg: 4.0,
            rocker_pitch_inertia_kg_m2: 0.12,
            bogie_mass_kg: 4.0,
            bogie_pitch_inertia_kg_m2: 0.083,
            front_axle_x_m: 0.5,
            middle_axle_x_m: 0.0,
            rear_axle_x_m: -0.5,
            rocker_pivot_height_m: 0.45,
            bogie_pivot_height_m: 0.30,
            motor_torque_limit_nm: 5.0,
            motor_no_load_speed_rad_s: 5.0,
            bogie_angle_limit_deg: 40.0,
            contact_damping_ratio: 1.0,
            slip_velocity_epsilon_m_s: 0.001,
            quadrature_points: FAST_POINTS,
            jacobian_interval: JACOBIAN_INTERVAL_DEFAULT,
            ruts: false,
        }
    }
}

/// The static sinkage of a wheel carrying `load_n` on `model`'s soil, m. A soil that cannot carry
/// the rover at rest is a config error naming `terrain.soil` (the masses, gravity, the wheel and
/// the soil do not go together), not a failed solve.
pub(crate) fn static_sinkage(model: &WongReece, load_n: f64) -> Result<f64> {
    match model.solve_sinkage(load_n, 0.0) {
        Ok(solution) => Ok(solution.sinkage_m),
        Err(e @ CoreError::LoadExceedsCapacity { .. }) => Err(CoreError::config(
            "terrain.soil",
            format!(
                "cannot carry the rover at rest: a wheel's static load (a third of the side's \
                 weight, the rover's masses × gravity_m_s2) is {load_n:.4} N, and {e}"
            ),
        )),
        Err(e) => Err(e),
    }
}

/// With slip-sinkage, the deepest a wheel under its static load may sink at full slip on virgin
/// soil, as a fraction of its radius: the rover refuses a soil whose `slip_sinkage_exponent`
/// digs it deeper (docs/physics.md, “Slip-sinkage”).
pub const MAX_DIGGING_SINKAGE_RATIO: f64 = 0.5;

/// With slip-sinkage on `model`'s soil (n₁ > 0), the wheel carrying `load_n` at full slip
/// (λ = 1: the exponent n + n₁, the deepest the digging slip takes it) must sink at most
/// [`MAX_DIGGING_SINKAGE_RATIO`] of its radius on virgin soil; else a config error naming the
/// soil's `slip_sinkage_exponent`, soil `soil_index` of the terrain (0 the base soil, then the
/// patches'). Where the wheels dig deeper, the rover under random
/// reversing torques diverges in a share of its episodes that grows with the depth (measured with
/// `scripts/random_torques.py`'s runs before this bound existed, with the soil memory's reload
/// line then at the virgin exponent: on `lunar-nominal`, n₁ = 0.78
/// digs to 63 mm = 0.42 r and no episode failed; n₁ = 1.0 digs to 85 mm = 0.57 r and up to 8%
/// of the `rough` episodes diverged). Ding et al. (2010) measured up to 7 times the static
/// sinkage at a slip of 0.6.
pub(crate) fn check_digging_sinkage(
    model: &WongReece,
    load_n: f64,
    soil_index: usize,
) -> Result<()> {
    let n1 = model.soil().slip_sinkage_exponent;
    if n1 <= 0.0 {
        return Ok(());
    }
    let r = model.wheel().radius_m;
    let limit = MAX_DIGGING_SINKAGE_RATIO * r;
    let sunk = match model.solve_sinkage(load_n, 1.0) {
        Ok(solution) if solution.sinkage_m <= limit => return Ok(()),
        Ok(solution) => format!("would dig to {:.1} mm", solution.sinkage_m * 1e3),
        Err(CoreError::LoadExceedsCapacity { .. }) => {
            "would sink without bound (the soil cannot carry it)".to_string()
        }
        Err(e) => return Err(e),
    };
    let path = match soil_index {
        0 => "terrain.soil.slip_sinkage_exponent".to_string(),
        i => format!("terrain.patches[{}].soil.slip_sinkage_exponent", i - 1),
    };
    Err(CoreError::config(
        path,
        format!(
            "{n1}: at full slip a wheel carrying its static load ({load_n:.4} N) {sunk}, deeper \
             than half its radius ({:.1} mm), where the rover's contacts are not held \
             (docs/physics.md, “Slip-sinkage”); a smaller n₁ or a stiffer soil keeps it \
             shallower",
            limit * 1e3
        ),
    ))
}

/// The largest physics step per motor time constant, h/τ_m (see
/// [`RoverConfig::check_spin_stability`]).
pub const MAX_STEP_PER_MOTOR_TIME_CONSTANT: f64 = 2.0;

/// The largest spin change the soil's grip may make in one step, rad/s (see
/// [`RoverConfig::check_soil_spin_stability`]).
pub const MAX_SOIL_SPIN_CHANGE_RAD_S: f64 = 1.0;

/// Entry angle of the contact over which [`RoverConfig::check_soil_spin_stability`] counts the
/// cohesion, rad.
const SOIL_REFERENCE_ENTRY_ANGLE_RAD: f64 = 0.5;

/// Default of [`RoverConfig::jacobian_interval`].
pub const JACOBIAN_INTERVAL_DEFAULT: usize = 1;

impl RoverConfig {
    /// Checks every field, naming it with the prefix `path` (e.g. `"rover"`).
    pub fn validate(&self, path: &str) -> Result<()> {
        let f = |name: &str| format!("{path}.{name}");
        check_range(&f("gravity_m_s2"), self.gravity_m_s2, 0.1, true, 30.0, true)?;
        self.wheel.validate(&f("wheel"))?;
        for (name, v, lo) in [
            ("wheel_mass_kg", self.wheel_mass_kg, 0.01),
            (
                "wheel_spin_inertia_kg_m2",
                self.wheel_spin_inertia_kg_m2,
                1e-5,
            ),
            ("body_mass_kg", self.body_mass_kg, 0.01),
            (
                "body_pitch_inertia_kg_m2",
                self.body_pitch_inertia_kg_m2,
                1e-4,
            ),
            ("rocker_mass_kg", self.rocker_mass_kg, 0.01),
            (
                "rocker_pitch_inertia_kg_m2",
                self.rocker_pitch_inertia_kg_m2,
                1e-4,
            ),
            ("bogie_mass_kg", self.bogie_mass_kg, 0.01),
            (
                "bogie_pitch_inertia_kg_m2",
                self.bogie_pitch_inertia_kg_m2,
                1e-4,
            ),
            ("motor_torque_limit_nm", self.motor_torque_limit_nm, 0.01),
        ] {
            check_range(&f(name), v, lo, true, 1e4, true)?;
        }
        check_range(
            &f("motor_no_load_speed_rad_s"),
            self.motor_no_load_speed_rad_s,
            0.1,
            true,
            1000.0,
            true,
        )?;
        for (name, v) in [
            ("body_com_x_m", self.body_com_x_m),
            ("front_axle_x_m", self.front_axle_x_m),
            ("middle_axle_x_m", self.middle_axle_x_m),
            ("rear_axle_x_m", self.rear_axle_x_m),
        ] {
            check_range(&f(name), v, -10.0, true, 10.0, true)?;
        }
        if !(self.front_axle_x_m > self.middle_axle_x_m
            && self.middle_axle_x_m > self.rear_axle_x_m)
        {
            return Err(CoreError::config(
                f("middle_axle_x_m"),
                format!(
                    "the axles must be ordered front > middle > rear, got {} > {} > {}",
                    self.front_axle_x_m, self.middle_axle_x_m, self.rear_axle_x_m
                ),
            ));
        }
        let wheelbase = self.front_axle_x_m - self.rear_axle_x_m;
        let longest = max_rut_wheelbase_m(self.wheel.radius_m);
        if self.ruts && wheelbase > longest {
            return Err(CoreError::config(
                f("ruts"),
                format!(
                    "ruts need a wheelbase (front to rear axle) of at most {longest} m with \
                     {} m wheels, the length of track the rut's window holds; this rover's is \
                     {wheelbase} m",
                    self.wheel.radius_m
                ),
            ));
        }
        let r = self.wheel.radius_m;
        check_range(
            &f("bogie_pivot_height_m"),
            self.bogie_pivot_height_m,
            r,
            false,
            10.0,
            true,
        )?;
        check_range(
            &f("rocker_pivot_height_m"),
            self.rocker_pivot_height_m,
            r,
            false,
            10.0,
            true,
        )?;
        check_range(
            &f("body_com_height_m"),
            self.body_com_height_m,
            0.0,
            false,
            10.0,
            true,
        )?;
        check_range(
            &f("bogie_angle_limit_deg"),
            self.bogie_angle_limit_deg,
            0.0,
            false,
            90.0,
            false,
        )?;
        check_range(
            &f("contact_damping_ratio"),
            self.contact_damping_ratio,
            0.0,
            true,
            10.0,
            true,
        )?;
        check_range(
            &f("slip_velocity_epsilon_m_s"),
            self.slip_velocity_epsilon_m_s,
            1e-6,
            true,
            1.0,
            true,
        )?;
        check_range(
            &f("jacobian_interval"),
            self.jacobian_interval as f64,
            1.0,
            true,
            100.0,
            true,
        )?;
        check_range(
            &f("quadrature_points"),
            self.quadrature_points as f64,
            2.0,
            true,
            64.0,
            true,
        )
    }

    /// The motor's mechanical time constant τ_m = Iw ω0 / T_s, s: the time the stall torque T_s
    /// takes to spin a free wheel of inertia Iw up to the no-load speed ω0.
    pub fn motor_time_constant_s(&self) -> f64 {
        self.wheel_spin_inertia_kg_m2 * self.motor_no_load_speed_rad_s / self.motor_torque_limit_nm
    }

    /// Checks the wheel-spin mode's stability at the physics step `physics_dt_s`: the step must
    /// not exceed [`MAX_STEP_PER_MOTOR_TIME_CONSTANT`] × τ_m ([`Self::motor_time_constant_s`]).
    ///
    /// Why: the motor envelope (the torque falling with spin, T_s (1 − ω/ω0)) is evaluated at the
    /// start of each step, so it is explicit in the integrator: for a free wheel it is explicit
    /// Euler on Iw ω̇ = T_s (1 − ω/ω0), ω − ω0 multiplied by (1 − h/τ_m) per step, which
    /// overshoots ω0 and rings down beyond h = τ_m and oscillates with a growing amplitude
    /// beyond h = 2 τ_m, its stability limit, which is the bound (the torque clamp caps the
    /// swing at about T_s h / Iw = (h/τ_m) ω0 per step, so beyond the bound the wheels chatter
    /// and trip the spin check of [`Rover::step`]; measured on flat ground at full and
    /// alternating torque, h/τ_m = 3.7 chatters at once, and beyond h/τ_m ≈ 40 the spin runs
    /// away). The defaults sit at h/τ_m = 0.1 (5 ms step, τ_m = 50 ms), the largest accepted
    /// step at 0.2, twenty and ten times inside. The error names both fields.
    pub fn check_spin_stability(&self, path: &str, physics_dt_s: f64) -> Result<()> {
        let tau = self.motor_time_constant_s();
        let ratio = physics_dt_s / tau;
        if ratio <= MAX_STEP_PER_MOTOR_TIME_CONSTANT {
            return Ok(());
        }
        Err(CoreError::config(
            format!("{path}.wheel_spin_inertia_kg_m2"),
            format!(
                "{} kg·m² is too small for control.physics_dt_s = {physics_dt_s} s: the motor's \
                 time constant τ_m = wheel_spin_inertia_kg_m2 × motor_no_load_speed_rad_s / \
                 motor_torque_limit_nm = {tau:.3e} s, and the step may be at most \
                 {MAX_STEP_PER_MOTOR_TIME_CONSTANT} τ_m (here {ratio:.3} τ_m); allowed \
                 wheel_spin_inertia_kg_m2 ≥ {:.3e} (or shorten control.physics_dt_s)",
                self.wheel_spin_inertia_kg_m2,
                physics_dt_s * self.motor_torque_limit_nm
                    / (MAX_STEP_PER_MOTOR_TIME_CONSTANT * self.motor_no_load_speed_rad_s),
            ),
        ))
    }

    /// Checks the wheel–soil spin mode's stability at the physics step `physics_dt_s` on each of
    /// `soils`: the spin the soil's grip can take out of a wheel in one step, Δω = h T_grip / Iw,
    /// must not exceed [`MAX_SOIL_SPIN_CHANGE_RAD_S`]. T_grip = r (W tan φ + c b r θ_ref) is the
    /// torque of the soil's shear strength under the static load W of a third of the side's
    /// weight, over a contact of entry angle θ_ref = 0.5 rad (that of the default rover's static
    /// sinkage); it is what the stiff, saturating shear law of the linearly implicit step swings
    /// between when the torque reverses.
    ///
    /// Measured on flat ground with torques reversed at every 50 ms (issue 14, finding 6), the
    /// wheels chatter (spins beyond six times the no-load speed, then a runaway) from
    /// Δω ≈ 1.2 rad/s (φ = 68° at a 5 ms step) up to 2–4 rad/s (a cohesion of 12 kPa at 5 ms,
    /// 4.3 kPa at 20 ms, Earth gravity, a 300 kg body at 9 ms) and 9.5 rad/s (30 kPa at 10 ms);
    /// the bound, 1 rad/s, is below every one of them. The defaults give 0.37 rad/s, the
    /// `rough` scenario's stickiest soil (800 Pa, 40°) 0.54, the stickiest accepted soil
    /// (3 kPa, 50°) 1.09 at 5 ms, which is refused (0.87 at 4 ms, accepted, and measured to run
    /// clean; see [`crate::physics::soil::MAX_COHESION_PA`]).
    pub fn check_soil_spin_stability(
        &self,
        path: &str,
        soils: &[crate::physics::soil::SoilParams],
        physics_dt_s: f64,
    ) -> Result<()> {
        let r = self.wheel.radius_m;
        let load_n = self.side_mass_kg() * self.gravity_m_s2 / NUM_WHEELS as f64;
        for soil in soils {
            let grip_n = load_n * soil.friction_angle_rad().tan()
                + soil.cohesion_pa * self.wheel.width_m * r * SOIL_REFERENCE_ENTRY_ANGLE_RAD;
            let change = physics_dt_s * r * grip_n / self.wheel_spin_inertia_kg_m2;
            if change > MAX_SOIL_SPIN_CHANGE_RAD_S {
                return Err(CoreError::config(
                    format!("{path}.wheel_spin_inertia_kg_m2"),
                    format!(
                        "{} kg·m² is too small for control.physics_dt_s = {physics_dt_s} s on a \
                         soil of cohesion {} Pa and friction angle {}° under a wheel load of \
                         {load_n:.4} N: the soil's grip torque r (W tan φ + c b r × 0.5) = \
                         {:.4} N·m changes the spin by {change:.3} rad/s per step, at most \
                         {MAX_SOIL_SPIN_CHANGE_RAD_S} rad/s is stable; allowed \
                         wheel_spin_inertia_kg_m2 ≥ {:.4e} (or shorten control.physics_dt_s, \
                         or lighten the load)",
                        self.wheel_spin_inertia_kg_m2,
                        soil.cohesion_pa,
                        soil.friction_angle_deg,
                        r * grip_n,
                        self.wheel_spin_inertia_kg_m2 * change / MAX_SOIL_SPIN_CHANGE_RAD_S,
                    ),
                ));
            }
        }
        Ok(())
    }

    /// Mass of the side (m0 = m/2), kg.
    pub fn side_mass_kg(&self) -> f64 {
        self.body_mass_kg + self.rocker_mass_kg + self.bogie_mass_kg + 3.0 * self.wheel_mass_kg
    }
}
