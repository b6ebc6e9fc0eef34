//! The planar rocker-bogie half-rover: dynamics, integrator, energy accounting (docs/physics.md:
//! “The rocker-bogie half-rover”, “Integration”, “Motors and energy”).
//!
//! # Model
//! One side of the rover under bilateral symmetry (the paper's m0 = m/2), side view, world frame x
//! forward and z up, angles counter-clockwise (a positive pitch lifts the nose). Three rigid bodies
//! and three wheel spins, in reduced coordinates:
//!
//! - the **main body with the rocker** (one rigid body per side under symmetry): pose of the rocker
//!   pivot P = (x, z) and pitch θ; it carries the front wheel;
//! - the **bogie**, hinged on the rocker at the bogie pivot, at angle β relative to the rocker; it
//!   carries the middle and rear wheels;
//! - the **wheel spins** ωᵢ, relative to the link that carries each wheel, positive for forward
//!   rolling (clockwise in this view). The motor torque uᵢ acts between wheel and link.
//!
//! Generalised velocity v = (ẋ, ż, θ̇, β̇, ω1, ω2, ω3). Wheel masses sit at their axles. The spin
//! kinetic energy is ½ Iw ωᵢ² with Iw the wheel's spin inertia including the reflected rotor and gear
//! inertia, which dominates, so it is taken on the motor-side (relative) rate.
//!
//! The equations of motion follow from virtual power (Kane's form):
//! M(q) v̇ = Σ Jᵀ F − Σ m Jᵀ (J̇ v) with the point Jacobians J of every mass and force point:
//! gravity at each centre of mass, the wheel–soil wrench at each contact, the motor torques, and a
//! stiff, damped bogie joint limit.
//!
//! # Contact
//! Each wheel circle meets the terrain profile in up to [`MAX_CONTACTS`] regions
//! ([`Terrain::wheel_contacts`]); each carries the Wong–Reece wrench of [`WongReece`] at the
//! penetration z along that contact's own normal n, with the tangent t (so ditch walls push along
//! their normal): a force W n + DP t at the axle and the soil torque T about it. The slip is taken
//! from the axle velocity along t and the wheel's absolute forward spin rate ω_abs = ωᵢ − Ω_link:
//! λ = (rω_abs − v_t)/max(|rω_abs|, |v_t|, v_eps), clamped to [−1, 1] (docs/physics.md, “Conventions”: Wu et al. 2011, eq. 3, regularised
//! with [`RoverConfig::slip_velocity_epsilon_m_s`]).
//!
//! Wong–Reece is a model of a wheel *rolling forward*: its stress distribution has an entry side.
//! For motion backwards the contact is mirrored (the same model in the reversed sense, with DP and
//! T negated), and within |v_t| < v_eps the two are blended linearly in v_t, so a wheel at rest
//! feels the symmetric average: no compaction resistance without motion, continuous through v = 0.
//!
//! The soil is not a spring: W(z) is the soil's plastic bearing response, and the contact adds a
//! normal damping −c vₙ with c = 2ζ√(k m_eff), k = ∂W/∂z at the current sinkage (at zero slip) and m_eff a third
//! of the side's mass, ζ = [`RoverConfig::contact_damping_ratio`] (critical by default): just what
//! keeps a landing wheel from bouncing. The normal force is clamped at zero (no adhesion). Beyond
//! z = r (only reached when a wall is hit hard) W continues with its slope at z = r, so a wheel
//! cannot tunnel through a wall.
//!
//! # Integration
//! Linearly implicit Euler in the velocities and positions (Baraff & Witkin 1998, *Large steps in
//! cloth simulation*; Hairer & Wanner, *Solving ODEs II*, §IV.9):
//! (M − h D − h² K) Δv = h (Q + h K v), v' = v + Δv, q' = q + h v', with D = ∂Q/∂v and K = ∂Q/∂q
//! of the contact and joint-limit forces (the stiff ones: the slip dynamics make ∂T/∂ω large at low
//! wheel speed). The contact partials in z, v_t and rω are analytic: the Wong–Reece quadrature
//! returns ∂/∂z and ∂/∂λ of its sums in the same pass as the forces
//! ([`WongReece::forces_and_partials_unchecked`]), chained through the slip, the forward/backward
//! blend and the unloading; the damping coefficient is held fixed in them. They are evaluated at
//! every step by default ([`RoverConfig::jacobian_interval`] = 1). A locked (braked) wheel replaces
//! its row by ωᵢ' = 0. Everything is fixed-size
//! (nalgebra `SMatrix`): a step allocates nothing.
//!
//! # Energy (docs/physics.md, “Motors and energy”)
//! E⁺ = ∫ Σ max(uᵢ ωᵢ, 0) dt (motor mechanical output, no regeneration), E_abs = ∫ Σ |uᵢ ωᵢ| dt and
//! E_net = ∫ Σ uᵢ ωᵢ dt, integrated with the end-of-step ωᵢ (the implicit scheme's rates).

use std::sync::Arc;

use nalgebra::{SMatrix, SVector, Vector2};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result, check_range};
use crate::terrain::{MAX_CONTACTS, Terrain, WheelContact};
use crate::terramechanics::{FAST_POINTS, WongReece};
use crate::wheel::Wheel;

/// Number of wheels on one side.
pub const NUM_WHEELS: usize = 3;
/// Degrees of freedom: x, z, θ, β and the three wheel spins.
pub const NUM_DOF: usize = 7;

type Mat7 = SMatrix<f64, NUM_DOF, NUM_DOF>;
type Vec7 = SVector<f64, NUM_DOF>;
type Vec2 = Vector2<f64>;

const IX: usize = 0;
const IZ: usize = 1;
const ITHETA: usize = 2;
const IBETA: usize = 3;
const IOMEGA: usize = 4;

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
    /// clean; see [`crate::soil::MAX_COHESION_PA`]).
    pub fn check_soil_spin_stability(
        &self,
        path: &str,
        soils: &[crate::soil::SoilParams],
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

/// Geometry derived once from a [`RoverConfig`], in the rocker frame (origin at the rocker pivot,
/// axes along the world's when θ = 0) and the bogie frame (origin at the bogie pivot).
#[derive(Debug, Clone, Copy)]
struct Geometry {
    /// Combined body + rocker: mass, centre of mass (rocker frame), pitch inertia about it.
    main_mass: f64,
    main_com_b: Vec2,
    main_inertia: f64,
    bogie_mass: f64,
    bogie_inertia: f64,
    /// Bogie pivot in the rocker frame.
    bogie_pivot_b: Vec2,
    /// Front axle in the rocker frame.
    front_axle_b: Vec2,
    /// Middle and rear axles in the bogie frame.
    middle_axle_g: Vec2,
    rear_axle_g: Vec2,
}

impl Geometry {
    fn new(c: &RoverConfig) -> Self {
        let h = c.rocker_pivot_height_m;
        let r = c.wheel.radius_m;
        let body = Vec2::new(c.body_com_x_m, c.body_com_height_m - h);
        let front_axle_b = Vec2::new(c.front_axle_x_m, r - h);
        let rocker = 0.5 * front_axle_b;
        let main_mass = c.body_mass_kg + c.rocker_mass_kg;
        let main_com_b = (c.body_mass_kg * body + c.rocker_mass_kg * rocker) / main_mass;
        let main_inertia = c.body_pitch_inertia_kg_m2
            + c.body_mass_kg * (body - main_com_b).norm_squared()
            + c.rocker_pitch_inertia_kg_m2
            + c.rocker_mass_kg * (rocker - main_com_b).norm_squared();
        let bogie_x = 0.5 * (c.middle_axle_x_m + c.rear_axle_x_m);
        let bogie_pivot_b = Vec2::new(bogie_x, c.bogie_pivot_height_m - h);
        let dz = r - c.bogie_pivot_height_m;
        Self {
            main_mass,
            main_com_b,
            main_inertia,
            bogie_mass: c.bogie_mass_kg,
            bogie_inertia: c.bogie_pitch_inertia_kg_m2,
            bogie_pivot_b,
            front_axle_b,
            middle_axle_g: Vec2::new(c.middle_axle_x_m - bogie_x, dz),
            rear_axle_g: Vec2::new(c.rear_axle_x_m - bogie_x, dz),
        }
    }
}

/// Position and velocity kinematics of one point of the mechanism.
#[derive(Debug, Clone, Copy)]
struct PointKin {
    /// World position, m.
    pos_w: Vec2,
    /// ∂p/∂θ and ∂p/∂β (∂p/∂x, ∂p/∂z are the unit vectors).
    d_theta: Vec2,
    d_beta: Vec2,
    /// J̇ v, m/s².
    jdot_v: Vec2,
}

impl PointKin {
    /// The 2 × 7 Jacobian applied to a generalised velocity.
    fn velocity(&self, v: &Vec7) -> Vec2 {
        Vec2::new(v[IX], v[IZ]) + self.d_theta * v[ITHETA] + self.d_beta * v[IBETA]
    }

    /// Adds Jᵀ f to a generalised force.
    fn add_force(&self, f: Vec2, q: &mut Vec7) {
        q[IX] += f.x;
        q[IZ] += f.y;
        q[ITHETA] += self.d_theta.dot(&f);
        q[IBETA] += self.d_beta.dot(&f);
    }

    /// The Jacobian as a 7-vector row along direction `dir`: dirᵀ J.
    fn row(&self, dir: Vec2) -> Vec7 {
        let mut row = Vec7::zeros();
        row[IX] = dir.x;
        row[IZ] = dir.y;
        row[ITHETA] = self.d_theta.dot(&dir);
        row[IBETA] = self.d_beta.dot(&dir);
        row
    }
}

/// The body's coordinates x, z, θ, β: the first four, on which every point's Jacobian row lives.
const BODY: usize = 4;
const _: () = assert!(IX == 0 && IZ == 1 && ITHETA == 2 && IBETA == BODY - 1 && IOMEGA == BODY);

/// m += α x yᵀ where x and y vanish outside the body's coordinates and, if given, the spin
/// coordinate `spin`: the same products and sums as nalgebra's `ger(α, x, y, 1)` (m_ij + (α y_j)
/// x_i), so the same bits, without the updates that would add zeros (a contact's rows touch the
/// body and its own wheel's spin, a mass point's the body only).
#[inline(always)]
fn ger_sparse(m: &mut Mat7, alpha: f64, x: &Vec7, y: &Vec7, spin: Option<usize>) {
    let columns = m.as_mut_slice();
    let mut update = |j: usize| {
        let val = alpha * y[j];
        let column = &mut columns[j * NUM_DOF..(j + 1) * NUM_DOF];
        for i in 0..BODY {
            column[i] += val * x[i];
        }
        if let Some(s) = spin {
            column[s] += val * x[s];
        }
    };
    for j in 0..BODY {
        update(j);
    }
    if let Some(s) = spin {
        update(s);
    }
}

fn rot(angle: f64, p: Vec2) -> Vec2 {
    let (s, c) = angle.sin_cos();
    Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
}

/// d/dφ of R(φ)p: R(φ) rotated a further 90°.
fn rot_d(angle: f64, p: Vec2) -> Vec2 {
    let r = rot(angle, p);
    Vec2::new(-r.y, r.x)
}

/// Pose of the rover: generalised positions.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Rocker pivot x (world), m.
    pub x_m: f64,
    /// Rocker pivot z (world), m.
    pub z_m: f64,
    /// Pitch of the body/rocker, rad, positive nose-up.
    pub pitch_rad: f64,
    /// Bogie angle relative to the rocker, rad, counter-clockwise.
    pub bogie_rad: f64,
}

/// Energy integrals of docs/physics.md, “Motors and energy”, J.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Energy {
    /// E⁺ = ∫ Σ max(uᵢ ωᵢ, 0) dt, motor mechanical output without regeneration, J.
    pub positive_j: f64,
    /// ∫ Σ |uᵢ ωᵢ| dt, J.
    pub absolute_j: f64,
    /// ∫ Σ uᵢ ωᵢ dt, J.
    pub net_j: f64,
}

/// The full dynamic state: positions, velocities, time and the energy integrals.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RoverState {
    /// Generalised positions.
    pub pose: Pose,
    /// Generalised velocities (ẋ m/s, ż m/s, θ̇ rad/s, β̇ rad/s, ω1..3 rad/s forward spin relative
    /// to the carrying link).
    pub velocity: [f64; NUM_DOF],
    /// Simulated time, s.
    pub time_s: f64,
    /// Energy integrals.
    pub energy: Energy,
}

/// What the wheel–soil contact of one wheel did in the last step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct WheelOutput {
    /// Slip ratio λ (the paper's eq. 3, docs/physics.md “Conventions”, regularised), in [−1, 1].
    pub slip: f64,
    /// Normal load: sum of the contact normal forces, N.
    pub normal_load_n: f64,
    /// Drawbar pull: sum of the contact tangential forces, N.
    pub drawbar_pull_n: f64,
    /// Soil torque about the axle, positive opposing forward spin, N·m.
    pub soil_torque_nm: f64,
    /// Sinkage (penetration of the deepest contact), m.
    pub sinkage_m: f64,
    /// Entry angle θ1 of the deepest contact, rad.
    pub entry_angle_rad: f64,
    /// Angle of the deepest contact's normal from the vertical, rad (positive: normal tilted
    /// backwards, i.e. the wheel is climbing).
    pub contact_angle_rad: f64,
    /// Number of contact regions (0 = airborne).
    pub contacts: usize,
    /// Index into [`Terrain::soils`] of the soil under the deepest contact (0 when airborne).
    pub soil_index: usize,
    /// Motor torque applied, N·m (after the limit; the holding torque for a locked wheel is not
    /// modelled and reported as 0).
    pub motor_torque_nm: f64,
    /// Forward spin rate relative to the link, rad/s.
    pub spin_rate_rad_s: f64,
    /// Absolute forward spin rate ω_abs = ωᵢ − Ω_link (the link's own pitch rate removed), rad/s:
    /// the rate the slip is taken from.
    pub absolute_spin_rate_rad_s: f64,
    /// Axle velocity along the contact tangent, m/s.
    pub tangential_speed_m_s: f64,
}

/// Per-step outputs of the rover for the env and the controllers.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RoverOutputs {
    /// Front, middle, rear.
    pub wheels: [WheelOutput; NUM_WHEELS],
    /// Body speed: the rocker pivot's velocity along the body's forward axis, m/s.
    pub body_speed_m_s: f64,
    /// Rocker pivot velocity (world), m/s.
    pub body_velocity_w: [f64; 2],
    /// Body pitch, rad (positive nose-up).
    pub pitch_rad: f64,
    /// Body pitch rate, rad/s.
    pub pitch_rate_rad_s: f64,
    /// Bogie angle relative to the rocker, rad.
    pub bogie_rad: f64,
}

/// Contact wrench in the contact frame and its partials, for one contact.
#[derive(Debug, Clone, Copy, Default)]
struct ContactWrench {
    normal_n: f64,
    tangential_n: f64,
    /// Soil torque, positive opposing forward spin.
    torque_nm: f64,
    slip: f64,
    entry_angle_rad: f64,
    /// The damping is unloading the contact (0 < N < W): DP and T scale with N.
    unloading: bool,
    /// The normal damping coefficient c = 2ζ√(k m_eff) of this contact, N·s/m.
    damping_ns_m: f64,
}

/// Partial derivatives of a [`ContactWrench`]'s normal force, tangential force and torque with
/// respect to [penetration z, axle speed along the tangent v_t, rim speed r ω_abs].
#[derive(Debug, Clone, Copy, Default)]
struct WrenchPartials {
    normal: [f64; 3],
    tangential: [f64; 3],
    torque: [f64; 3],
}

/// The simulated half-rover on a terrain.
#[derive(Debug, Clone)]
pub struct Rover {
    config: RoverConfig,
    geometry: Geometry,
    terrain: Arc<Terrain>,
    /// One Wong–Reece model per soil of the terrain (index = `Terrain::soil_index`).
    models: Arc<[WongReece]>,
    state: RoverState,
    outputs: RoverOutputs,
    brakes: [bool; NUM_WHEELS],
    /// Static sinkage of a wheel carrying a third of the side's weight on the base soil, m.
    static_sinkage_m: f64,
    /// The stiff partials of the last evaluation, reused for `jacobian_interval` steps.
    jacobian: Option<JacobianCache>,
}

/// The stiff partials D, K and the contact stiffnesses of one evaluation, and their age.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct JacobianCache {
    damping: Mat7,
    stiffness: Mat7,
    /// ∂W/∂z per wheel and contact region, N/m.
    normal_stiffness: Stiffnesses,
    /// The contact regions they were evaluated for.
    contacts: ContactKey,
    /// Steps they have been used for.
    age: usize,
}

type Stiffnesses = [[f64; MAX_CONTACTS]; NUM_WHEELS];

/// Which contact regions each wheel has: their count, soil and normal direction. Reused partials
/// stay valid while it matches (see [`ContactKey::matches`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
struct ContactKey {
    counts: [usize; NUM_WHEELS],
    soils: [[usize; MAX_CONTACTS]; NUM_WHEELS],
    /// x component of each contact's unit normal (its tilt), dimensionless.
    normal_x: [[f64; MAX_CONTACTS]; NUM_WHEELS],
}

impl ContactKey {
    /// The tilt change beyond which a contact is a different one (a wheel passing from a ditch's
    /// floor to its wall): 0.05 in the normal's x component, about 3°.
    const TILT_TOLERANCE: f64 = 0.05;

    fn matches(&self, other: &Self) -> bool {
        self.counts == other.counts
            && self.soils == other.soils
            && (0..NUM_WHEELS).all(|i| {
                (0..self.counts[i]).all(|k| {
                    (self.normal_x[i][k] - other.normal_x[i][k]).abs() <= Self::TILT_TOLERANCE
                })
            })
    }
}

/// What [`Rover::snapshot`] saves: everything a step or a reset changes — the state, the
/// outputs, the brakes and the reused partials. Serialisable (the env's saved state carries it),
/// so a rover restored from it continues bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RoverSnapshot {
    /// The dynamic state.
    pub state: RoverState,
    /// The outputs.
    pub outputs: RoverOutputs,
    /// Locked wheels.
    brakes: [bool; NUM_WHEELS],
    jacobian: Option<JacobianCache>,
}

/// The largest physics step accepted, s.
pub const MAX_PHYSICS_DT_S: f64 = 0.2;
const BOGIE_LIMIT_STIFFNESS_NM_RAD: f64 = 2000.0;
const BOGIE_LIMIT_DAMPING_NMS_RAD: f64 = 100.0;
/// A generalised speed beyond this is a runaway state (m/s or rad/s).
const RUNAWAY_SPEED: f64 = 1e3;
/// A wheel spinning this many times faster than its motor's no-load speed plus its rolling rate
/// over the ground is a runaway state (see [`Rover::step`]). 6 is generous: the motor envelope
/// stops the motor's torque at ω0, and a rolling wheel turns at the axle's speed over r; the
/// runaway of issue 14 (finding 3) reached about ten times that bound before it threw the rover
/// over. (Before the soil-grip check refused them, heavy rovers reversing their torque at every
/// step rang at 3–5 times it in the 0.1–10× scan; the factor leaves room for bounded ringing.)
pub const SPIN_RUNAWAY_FACTOR: f64 = 6.0;

impl Rover {
    /// Builds a rover on `terrain`, placed at rest with its rocker pivot at x = `x0_m`.
    pub fn new(config: RoverConfig, terrain: Arc<Terrain>, x0_m: f64) -> Result<Self> {
        config.validate("rover")?;
        let models = terrain
            .soils()
            .iter()
            .map(|s| WongReece::new(config.wheel, *s, config.quadrature_points))
            .collect::<Result<Arc<[_]>>>()?;
        // Build every soil's contact-stiffness table now, so that no step allocates (a wheel
        // first meeting a soil patch would otherwise build it mid-step).
        for model in models.iter() {
            model.zero_slip_stiffness(0.0);
        }
        let load = config.side_mass_kg() * config.gravity_m_s2 / NUM_WHEELS as f64;
        let static_sinkage_m = static_sinkage(&models[0], load)?;
        let mut rover = Self {
            geometry: Geometry::new(&config),
            config,
            terrain,
            models,
            state: RoverState::default(),
            outputs: RoverOutputs::default(),
            brakes: [false; NUM_WHEELS],
            static_sinkage_m,
            jacobian: None,
        };
        rover.reset(x0_m)?;
        Ok(rover)
    }

    /// The configuration.
    pub fn config(&self) -> &RoverConfig {
        &self.config
    }

    /// The terrain.
    pub fn terrain(&self) -> &Arc<Terrain> {
        &self.terrain
    }

    /// The wheel–soil model of each soil of the terrain (index = [`WheelOutput::soil_index`]).
    pub fn models(&self) -> &Arc<[WongReece]> {
        &self.models
    }

    /// The current state.
    pub fn state(&self) -> &RoverState {
        &self.state
    }

    /// Outputs of the last step. The body quantities are at the current state; the wheel–soil
    /// quantities (slip, loads, soil torque, spin and axle speeds) are those the last step's
    /// forces were evaluated at, i.e. its start state, one physics step behind, unless
    /// [`Rover::refresh_outputs`] was called since.
    pub fn outputs(&self) -> &RoverOutputs {
        &self.outputs
    }

    /// Replaces the state (e.g. to restore a snapshot). Checks that it is finite.
    pub fn set_state(&mut self, state: RoverState) -> Result<()> {
        let p = state.pose;
        let e = state.energy;
        let finite = [p.x_m, p.z_m, p.pitch_rad, p.bogie_rad, state.time_s]
            .iter()
            .chain(&[e.positive_j, e.absolute_j, e.net_j])
            .chain(state.velocity.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(CoreError::input("state", "every field must be finite"));
        }
        self.state = state;
        self.jacobian = None;
        self.outputs = self.evaluate_outputs();
        Ok(())
    }

    /// Everything a step changes, to put back with [`Self::restore`] (cheap: it is `Copy`).
    pub fn snapshot(&self) -> RoverSnapshot {
        RoverSnapshot {
            state: self.state,
            outputs: self.outputs,
            brakes: self.brakes,
            jacobian: self.jacobian,
        }
    }

    /// Puts back a [`Self::snapshot`] taken from this rover (or from one of the same config on the
    /// same terrain): later steps are those that would have followed it.
    pub fn restore(&mut self, snapshot: RoverSnapshot) {
        self.state = snapshot.state;
        self.outputs = snapshot.outputs;
        self.brakes = snapshot.brakes;
        self.jacobian = snapshot.jacobian;
    }

    /// Checks a snapshot from outside (a saved state) before [`Self::restore`]: every number
    /// finite, contact counts and soil indices within range.
    pub fn check_snapshot(&self, snapshot: &RoverSnapshot) -> Result<()> {
        let s = &snapshot.state;
        let p = s.pose;
        let e = s.energy;
        let o = &snapshot.outputs;
        let mut numbers: Vec<f64> = vec![p.x_m, p.z_m, p.pitch_rad, p.bogie_rad, s.time_s];
        numbers.extend([e.positive_j, e.absolute_j, e.net_j]);
        numbers.extend(s.velocity);
        numbers.extend([
            o.pitch_rad,
            o.pitch_rate_rad_s,
            o.bogie_rad,
            o.body_speed_m_s,
        ]);
        numbers.extend(o.body_velocity_w);
        for w in &o.wheels {
            numbers.extend([
                w.slip,
                w.normal_load_n,
                w.drawbar_pull_n,
                w.soil_torque_nm,
                w.sinkage_m,
                w.entry_angle_rad,
                w.contact_angle_rad,
                w.motor_torque_nm,
                w.spin_rate_rad_s,
                w.absolute_spin_rate_rad_s,
                w.tangential_speed_m_s,
            ]);
        }
        if let Some(j) = &snapshot.jacobian {
            numbers.extend(j.damping.iter().chain(j.stiffness.iter()));
            numbers.extend(j.normal_stiffness.iter().flatten());
            numbers.extend(j.contacts.normal_x.iter().flatten());
        }
        if let Some(bad) = numbers.iter().find(|v| !v.is_finite()) {
            return Err(CoreError::input(
                "state",
                format!("the rover state holds a non-finite number ({bad})"),
            ));
        }
        let soils = self.models.len();
        let bad_wheel = o
            .wheels
            .iter()
            .any(|w| w.contacts > MAX_CONTACTS || w.soil_index >= soils);
        let bad_key = snapshot.jacobian.is_some_and(|j| {
            j.contacts.counts.iter().any(|&c| c > MAX_CONTACTS)
                || j.contacts.soils.iter().flatten().any(|&k| k >= soils)
        });
        if bad_wheel || bad_key {
            return Err(CoreError::input(
                "state",
                format!(
                    "the rover state names a contact count above {MAX_CONTACTS} or a soil \
                     beyond this terrain's {soils}"
                ),
            ));
        }
        Ok(())
    }

    /// Locks (true) or releases the wheels; a locked wheel's spin is held at zero.
    pub fn set_brakes(&mut self, brakes: [bool; NUM_WHEELS]) {
        self.brakes = brakes;
    }

    /// Static sinkage used to place the rover, m.
    pub fn static_sinkage_m(&self) -> f64 {
        self.static_sinkage_m
    }

    /// Places the rover at rest with its rocker pivot at x = `x0_m`, each wheel sunk by the static
    /// sinkage of a third of the side's weight into the terrain under it (Newton on z, θ, β).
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
        let limit = crate::terrain::COORDINATE_LIMIT_M;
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
    fn solve_placement(&self, mut pose: Pose, robust: bool) -> std::result::Result<Pose, String> {
        let r = self.config.wheel.radius_m;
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

    /// World positions of the front, middle and rear axles, m.
    pub fn axle_positions(&self) -> [[f64; 2]; NUM_WHEELS] {
        self.axle_positions_at(&self.state.pose)
    }

    fn axle_positions_at(&self, pose: &Pose) -> [[f64; 2]; NUM_WHEELS] {
        let k = self.kinematics(pose, &Vec7::zeros());
        [k.axles[0].pos_w, k.axles[1].pos_w, k.axles[2].pos_w].map(|p| [p.x, p.y])
    }

    /// Advances the state by one physics step of `dt_s` seconds with motor torques `torques_nm`
    /// (N·m, forward positive), each clamped to the motor's envelope at the wheel's current spin
    /// ([`Self::torque_bounds`]). On error the state is unchanged.
    ///
    /// A state no physical rover reaches is [`CoreError::Diverged`]: a non-finite or runaway
    /// generalised speed (beyond 1000 m/s or rad/s), or a wheel spinning more than
    /// [`SPIN_RUNAWAY_FACTOR`] times faster than its motor's no-load speed plus its axle's
    /// rolling rate over the ground and its link's rate: the motor cannot drive it there and
    /// the soil only rolls it along, so such a spin is the integrator making energy.
    pub fn step(&mut self, torques_nm: &[f64; NUM_WHEELS], dt_s: f64) -> Result<()> {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= MAX_PHYSICS_DT_S) {
            return Err(CoreError::input(
                "dt",
                format!("{dt_s} s is outside (0, {MAX_PHYSICS_DT_S}]"),
            ));
        }
        if let Some(i) = torques_nm.iter().position(|t| !t.is_finite()) {
            return Err(CoreError::input(
                "torques",
                format!("torque of wheel {i} is {} (must be finite)", torques_nm[i]),
            ));
        }
        let mut u = [0.0; NUM_WHEELS];
        for i in 0..NUM_WHEELS {
            let (lo, hi) = self.torque_bounds(i).unwrap_or((0.0, 0.0));
            u[i] = if self.brakes[i] {
                0.0
            } else {
                torques_nm[i].clamp(lo, hi)
            };
        }
        self.integrate(&u, dt_s)
    }

    /// The motor torque envelope [lo, hi] of wheel `wheel` (0 front, 1 middle, 2 rear; `None`
    /// beyond) at its current spin rate ω, N·m:
    /// hi = T_s clamp(1 − ω/ω0, 0, 1), lo = −T_s clamp(1 + ω/ω0, 0, 1) with the stall torque T_s
    /// and the no-load speed ω0 (evaluated at the start of the step).
    pub fn torque_bounds(&self, wheel: usize) -> Option<(f64, f64)> {
        let stall = self.config.motor_torque_limit_nm;
        let spin = *self
            .state
            .velocity
            .get(IOMEGA + wheel)
            .filter(|_| wheel < NUM_WHEELS)?;
        let ratio = spin / self.config.motor_no_load_speed_rad_s;
        Some((
            -stall * (1.0 + ratio).clamp(0.0, 1.0),
            stall * (1.0 - ratio).clamp(0.0, 1.0),
        ))
    }

    /// Kinematics of every mass and force point at `pose` with velocity `v` (for J̇ v).
    fn kinematics(&self, pose: &Pose, v: &Vec7) -> Kinematics {
        let g = &self.geometry;
        let p = Vec2::new(pose.x_m, pose.z_m);
        let (th, be) = (pose.pitch_rad, pose.bogie_rad);
        let (thd, bed) = (v[ITHETA], v[ITHETA] + v[IBETA]);
        let rocker_point = |a: Vec2| PointKin {
            pos_w: p + rot(th, a),
            d_theta: rot_d(th, a),
            d_beta: Vec2::zeros(),
            jdot_v: -thd * thd * rot(th, a),
        };
        let bogie_point = |c: Vec2| PointKin {
            pos_w: p + rot(th, g.bogie_pivot_b) + rot(th + be, c),
            d_theta: rot_d(th, g.bogie_pivot_b) + rot_d(th + be, c),
            d_beta: rot_d(th + be, c),
            jdot_v: -thd * thd * rot(th, g.bogie_pivot_b) - bed * bed * rot(th + be, c),
        };
        Kinematics {
            main_com: rocker_point(g.main_com_b),
            bogie_com: bogie_point(Vec2::zeros()),
            axles: [
                rocker_point(g.front_axle_b),
                bogie_point(g.middle_axle_g),
                bogie_point(g.rear_axle_g),
            ],
        }
    }

    /// The contact law of one contact: the wrench at penetration `z`, axle speed along the tangent
    /// `v_t`, rim speed `r ω_abs` and normal speed `v_n` (see the module docs), and, if
    /// `PARTIALS`, its partial derivatives with respect to z, v_t and r ω_abs (at fixed v_n and
    /// fixed damping coefficient), from the analytic partials of the Wong–Reece quadrature by the
    /// chain rule through the slip, the forward/backward blend and the unloading. Also returns the
    /// contact stiffness k = ∂W/∂z at zero slip
    /// ([`WongReece::zero_slip_stiffness`]) that the damping and the wall extension used: the
    /// given `stiffness`, or if `None` this penetration's.
    fn contact_law<const PARTIALS: bool>(
        &self,
        model: &WongReece,
        z: f64,
        v_t: f64,
        rim_speed: f64,
        v_n: f64,
        stiffness: Option<f64>,
    ) -> (ContactWrench, WrenchPartials, f64) {
        let eps = self.config.slip_velocity_epsilon_m_s;
        let r = self.config.wheel.radius_m;
        let den = rim_speed.abs().max(v_t.abs()).max(eps);
        let raw_slip = (rim_speed - v_t) / den;
        let slip_fwd = raw_slip.clamp(-1.0, 1.0);
        // ∂λ/∂(r ω) and ∂λ/∂v_t of λ = (rω − v_t)/max(|rω|, |v_t|, ε), zero where clamped.
        let (dslip_drim, dslip_dvt) = if !PARTIALS || raw_slip.abs() > 1.0 {
            (0.0, 0.0)
        } else if den == rim_speed.abs() && den > eps {
            ((1.0 - raw_slip * rim_speed.signum()) / den, -1.0 / den)
        } else if den == v_t.abs() && den > eps {
            (1.0 / den, (-1.0 - raw_slip * v_t.signum()) / den)
        } else {
            (1.0 / den, -1.0 / den)
        };
        let z_eval = z.min(r);
        // Each Wong–Reece evaluation as (W, DP, T) and its (∂/∂z, ∂/∂λ) pairs.
        let eval = |slip: f64| {
            if PARTIALS {
                let (f, p) = model.forces_and_partials_unchecked(z_eval, slip);
                (
                    [f.normal_force_n, f.drawbar_pull_n, f.soil_torque_nm],
                    [
                        [p.normal_force_dz, p.normal_force_dslip],
                        [p.drawbar_pull_dz, p.drawbar_pull_dslip],
                        [p.soil_torque_dz, p.soil_torque_dslip],
                    ],
                    f.entry_angle_rad,
                )
            } else {
                let f = model.forces_unchecked(z_eval, slip);
                (
                    [f.normal_force_n, f.drawbar_pull_n, f.soil_torque_nm],
                    [[0.0; 2]; 3],
                    f.entry_angle_rad,
                )
            }
        };
        // The wrench (W, DP, T) and its partials per [z, v_t, rim].
        let mut wrench = [0.0; 3];
        let mut d = [[0.0; 3]; 3];
        let fwd_entry;
        // Adds `weight` × the forward contact at λ (sign +1) or the mirrored one at −λ, whose DP
        // and T are negated (sign −1), and the same share of its partials.
        let add = |wrench: &mut [f64; 3],
                   d: &mut [[f64; 3]; 3],
                   (f, p, _): &([f64; 3], [[f64; 2]; 3], f64),
                   sign: f64,
                   weight: f64| {
            for q in 0..3 {
                let k = weight * if q == 0 { 1.0 } else { sign };
                wrench[q] += k * f[q];
                let dslip = k * sign * p[q][1];
                d[q][0] += k * p[q][0];
                d[q][1] += dslip * dslip_dvt;
                d[q][2] += dslip * dslip_drim;
            }
        };
        if v_t.abs() < eps {
            // Blend with the mirrored (backward-rolling) contact: at rest the average is symmetric.
            let weight = 0.5 + 0.5 * v_t / eps;
            let fwd = eval(slip_fwd);
            let bwd = eval(-slip_fwd);
            fwd_entry = fwd.2;
            add(&mut wrench, &mut d, &fwd, 1.0, weight);
            add(&mut wrench, &mut d, &bwd, -1.0, 1.0 - weight);
            // ∂weight/∂v_t = 1/(2ε) times (forward − mirrored).
            for (q, dq) in d.iter_mut().enumerate() {
                let flip = if q == 0 { 1.0 } else { -1.0 };
                dq[1] += 0.5 / eps * (fwd.0[q] - flip * bwd.0[q]);
            }
        } else if v_t < 0.0 {
            let bwd = eval(-slip_fwd);
            fwd_entry = bwd.2;
            add(&mut wrench, &mut d, &bwd, -1.0, 1.0);
        } else {
            let fwd = eval(slip_fwd);
            fwd_entry = fwd.2;
            add(&mut wrench, &mut d, &fwd, 1.0, 1.0);
        }
        let stiffness = stiffness.unwrap_or_else(|| model.zero_slip_stiffness(z_eval));
        let [mut w, dp, t] = wrench;
        if z > r {
            // Beyond z = r the forces are those at r (no z-dependence) and W continues linearly.
            w += stiffness * (z - r);
            d[0][0] = stiffness;
            d[1][0] = 0.0;
            d[2][0] = 0.0;
        }
        let m_eff = self.config.side_mass_kg() / NUM_WHEELS as f64;
        let damping = 2.0 * self.config.contact_damping_ratio * (stiffness.max(0.0) * m_eff).sqrt();
        let normal = (w - damping * v_n).max(0.0);
        // A wheel lifting off faster than the damping allows unloads the soil: the shear stresses
        // (DP and T) fall with the normal force instead of acting with no load.
        let unload = if w > 0.0 { (normal / w).min(1.0) } else { 0.0 };
        let unloading = normal > 0.0 && unload < 1.0;
        let mut partials = WrenchPartials::default();
        if PARTIALS {
            let [dw_all, dtan_all, dtq_all] = d;
            for x in 0..3 {
                let dw = dw_all[x];
                let dnormal = if normal > 0.0 { dw } else { 0.0 };
                // unload = N/W = 1 − c vₙ/W while unloading: ∂unload = c vₙ ∂W / W².
                let dunload = if unloading {
                    damping * v_n * dw / (w * w)
                } else {
                    0.0
                };
                partials.normal[x] = dnormal;
                partials.tangential[x] = dtan_all[x] * unload + dp * dunload;
                partials.torque[x] = dtq_all[x] * unload + t * dunload;
            }
        }
        let wrench = ContactWrench {
            normal_n: normal,
            tangential_n: dp * unload,
            torque_nm: t * unload,
            slip: slip_fwd,
            entry_angle_rad: fwd_entry,
            unloading,
            damping_ns_m: damping,
        };
        (wrench, partials, stiffness)
    }

    /// Generalised forces Q(q, v) and, if `jac` is given, their stiff partials D = ∂Q/∂v and
    /// K = ∂Q/∂q. Also returns the per-wheel outputs and the contact stiffnesses ∂W/∂z used:
    /// those of `known_stiffness` where given (a reused evaluation), else evaluated.
    fn forces(
        &self,
        kin: &Kinematics,
        pose: &Pose,
        v: &Vec7,
        u: &[f64; NUM_WHEELS],
        mut jac: Option<(&mut Mat7, &mut Mat7)>,
        known_stiffness: Option<&Stiffnesses>,
    ) -> (Vec7, [WheelOutput; NUM_WHEELS], Stiffnesses, ContactKey) {
        let mut stiffnesses = [[0.0; MAX_CONTACTS]; NUM_WHEELS];
        let mut key = ContactKey::default();
        let c = &self.config;
        let g = c.gravity_m_s2;
        let r = c.wheel.radius_m;
        let mut q = Vec7::zeros();
        // Gravity and the velocity-product terms −m Jᵀ (J̇ v) of every point mass.
        let wheel_mass = c.wheel_mass_kg;
        for (point, mass) in [
            (&kin.main_com, self.geometry.main_mass),
            (&kin.bogie_com, self.geometry.bogie_mass),
            (&kin.axles[0], wheel_mass),
            (&kin.axles[1], wheel_mass),
            (&kin.axles[2], wheel_mass),
        ] {
            point.add_force(Vec2::new(0.0, -mass * g) - mass * point.jdot_v, &mut q);
        }
        // Bogie end stop.
        let limit = c.bogie_angle_limit_deg.to_radians();
        let excess = pose.bogie_rad - pose.bogie_rad.clamp(-limit, limit);
        let stop =
            -(BOGIE_LIMIT_STIFFNESS_NM_RAD * excess + BOGIE_LIMIT_DAMPING_NMS_RAD * v[IBETA]);
        // The stop only pushes back into range; leaving it fast must not pull (no adhesion).
        if excess != 0.0 && stop * excess < 0.0 {
            q[IBETA] += stop;
            if let Some((d, k)) = jac.as_mut() {
                d[(IBETA, IBETA)] -= BOGIE_LIMIT_DAMPING_NMS_RAD;
                k[(IBETA, IBETA)] -= BOGIE_LIMIT_STIFFNESS_NM_RAD;
            }
        }
        let mut outputs = [WheelOutput::default(); NUM_WHEELS];
        for (i, axle) in kin.axles.iter().enumerate() {
            let omega = IOMEGA + i;
            q[omega] += u[i];
            // Rate of the link carrying the wheel, and its column(s).
            let link_rate = if i == 0 {
                v[ITHETA]
            } else {
                v[ITHETA] + v[IBETA]
            };
            let spin_abs = v[omega] - link_rate;
            // d(spin_abs)/dv as a row.
            let mut spin_row = Vec7::zeros();
            spin_row[omega] = 1.0;
            spin_row[ITHETA] = -1.0;
            if i > 0 {
                spin_row[IBETA] = -1.0;
            }
            let v_axle = axle.velocity(v);
            let mut contacts = [WheelContact::default(); MAX_CONTACTS];
            let n_contacts =
                self.terrain
                    .wheel_contacts(axle.pos_w.x, axle.pos_w.y, r, &mut contacts);
            let out = &mut outputs[i];
            out.contacts = n_contacts;
            out.motor_torque_nm = u[i];
            out.spin_rate_rad_s = v[omega];
            out.absolute_spin_rate_rad_s = spin_abs;
            for (k, contact) in contacts[..n_contacts].iter().enumerate() {
                let model = &self.models[contact.soil_index.min(self.models.len() - 1)];
                let n = Vec2::new(contact.normal_w[0], contact.normal_w[1]);
                let t = Vec2::new(contact.tangent_w[0], contact.tangent_w[1]);
                let z = contact.penetration_m;
                let (v_t, v_n) = (t.dot(&v_axle), n.dot(&v_axle));
                let rim = r * spin_abs;
                let known = known_stiffness.map(|known| known[i][k]);
                let (w, dw, stiffness) = if jac.is_some() {
                    self.contact_law::<true>(model, z, v_t, rim, v_n, known)
                } else {
                    self.contact_law::<false>(model, z, v_t, rim, v_n, known)
                };
                stiffnesses[i][k] = stiffness;
                key.soils[i][k] = contact.soil_index;
                key.normal_x[i][k] = n.x;
                axle.add_force(w.normal_n * n + w.tangential_n * t, &mut q);
                // Soil torque T (opposing forward spin) acts on the wheel body, whose forward spin
                // is spin_abs: Q += −T ∂(spin_abs)/∂v.
                q -= w.torque_nm * spin_row;
                if k == 0 {
                    out.slip = w.slip;
                    out.sinkage_m = z;
                    out.entry_angle_rad = w.entry_angle_rad;
                    out.contact_angle_rad = -n.x.atan2(n.y);
                    out.tangential_speed_m_s = v_t;
                    out.soil_index = contact.soil_index;
                }
                out.normal_load_n += w.normal_n;
                out.drawbar_pull_n += w.tangential_n;
                out.soil_torque_nm += w.torque_nm;
                if let Some((d, kq)) = jac.as_mut() {
                    // The damping acts on the normal force only while the contact carries load.
                    let damping = if w.normal_n > 0.0 {
                        w.damping_ns_m
                    } else {
                        0.0
                    };
                    let row_t = axle.row(t);
                    let row_n = axle.row(n);
                    // (∂/∂z, ∂/∂v_t, ∂/∂rim) of the normal force, tangential force and torque.
                    let (pn, pt, pq) = (dw.normal, dw.tangential, dw.torque);
                    // ∂(wrench)/∂v as rows, then Q = A·wrench with A = [Jᵀn, Jᵀt, −spin_row].
                    let dn_dv = pn[1] * row_t + pn[2] * r * spin_row - damping * row_n;
                    // While unloading, DP and T scale with N = W − c vₙ: ∂/∂vₙ = −(DP, T) c / N.
                    let (dtan_dvn, dtq_dvn) = if w.unloading {
                        (
                            -w.tangential_n * damping / w.normal_n,
                            -w.torque_nm * damping / w.normal_n,
                        )
                    } else {
                        (0.0, 0.0)
                    };
                    let dt_dv = pt[1] * row_t + pt[2] * r * spin_row + dtan_dvn * row_n;
                    let dtq_dv = pq[1] * row_t + pq[2] * r * spin_row + dtq_dvn * row_n;
                    // D += Jᵀn ∂N/∂v + Jᵀt ∂DP/∂v − spin_row ∂T/∂v (rank-one updates in place).
                    let spin = Some(IOMEGA + i);
                    ger_sparse(d, 1.0, &row_n, &dn_dv, spin);
                    ger_sparse(d, 1.0, &row_t, &dt_dv, spin);
                    ger_sparse(d, -1.0, &spin_row, &dtq_dv, spin);
                    // Penetration falls as the axle moves along n: ∂z/∂q = −nᵀJ.
                    let dq_dz = row_n * pn[0] + row_t * pt[0] - spin_row * pq[0];
                    ger_sparse(kq, -1.0, &dq_dz, &row_n, spin);
                }
            }
        }
        for (count, out) in key.counts.iter_mut().zip(&outputs) {
            *count = out.contacts;
        }
        (q, outputs, stiffnesses, key)
    }

    fn mass_matrix(&self, kin: &Kinematics) -> Mat7 {
        let c = &self.config;
        let geo = &self.geometry;
        let mut m = Mat7::zeros();
        let mut add_point = |p: &PointKin, mass: f64| {
            let rx = p.row(Vec2::new(1.0, 0.0));
            let rz = p.row(Vec2::new(0.0, 1.0));
            ger_sparse(&mut m, mass, &rx, &rx, None);
            ger_sparse(&mut m, mass, &rz, &rz, None);
        };
        add_point(&kin.main_com, geo.main_mass);
        add_point(&kin.bogie_com, geo.bogie_mass);
        for axle in &kin.axles {
            add_point(axle, c.wheel_mass_kg);
        }
        m[(ITHETA, ITHETA)] += geo.main_inertia + geo.bogie_inertia;
        m[(ITHETA, IBETA)] += geo.bogie_inertia;
        m[(IBETA, ITHETA)] += geo.bogie_inertia;
        m[(IBETA, IBETA)] += geo.bogie_inertia;
        for i in 0..NUM_WHEELS {
            m[(IOMEGA + i, IOMEGA + i)] += c.wheel_spin_inertia_kg_m2;
        }
        m
    }

    /// One step of the linearly implicit Euler scheme (see the module docs) from the current
    /// state under the clamped torques `u`; on success it stores the new state, its outputs and
    /// the partials used, on an error it changes nothing. (It writes them in place at the end
    /// rather than returning them: they are ≈ 1.8 KB, and their copies cost a few per cent of a
    /// step.)
    fn integrate(&mut self, u: &[f64; NUM_WHEELS], h: f64) -> Result<()> {
        let s = &self.state;
        let v = Vec7::from_column_slice(&s.velocity);
        let kin = self.kinematics(&s.pose, &v);
        let fresh = || {
            let mut d = Mat7::zeros();
            let mut k = Mat7::zeros();
            let (q, outputs, stiffness, contacts) =
                self.forces(&kin, &s.pose, &v, u, Some((&mut d, &mut k)), None);
            let cache = JacobianCache {
                damping: d,
                stiffness: k,
                normal_stiffness: stiffness,
                contacts,
                age: 1,
            };
            (q, outputs, cache)
        };
        // The last evaluation's partials while they may be reused and its contacts still hold,
        // else fresh ones (stored at the end, on success; a reuse only ages the stored ones).
        let mut reused = None;
        if let Some(c) = self
            .jacobian
            .as_ref()
            .filter(|c| c.age < self.config.jacobian_interval)
        {
            let (q, outputs, _, contacts) =
                self.forces(&kin, &s.pose, &v, u, None, Some(&c.normal_stiffness));
            if contacts.matches(&c.contacts) {
                reused = Some((q, outputs, c));
            }
        }
        let mut fresh_cache = None;
        let (q, wheel_outputs, cache) = match reused {
            Some(r) => r,
            None => {
                let (q, outputs, cache) = fresh();
                (q, outputs, &*fresh_cache.insert(cache))
            }
        };
        let (d, k) = (&cache.damping, &cache.stiffness);
        let mass = self.mass_matrix(&kin);
        let mut system = mass - h * d - (h * h) * k;
        let mut rhs = h * (q + h * (k * v));
        for i in 0..NUM_WHEELS {
            if self.brakes[i] {
                let row = IOMEGA + i;
                system.row_mut(row).fill(0.0);
                system[(row, row)] = 1.0;
                rhs[row] = -v[row];
            }
        }
        let diverged = |reason: String| CoreError::Diverged {
            time_s: s.time_s,
            reason,
        };
        let dv = system
            .lu()
            .solve(&rhs)
            .ok_or_else(|| diverged("singular implicit system".into()))?;
        let v_new = v + dv;
        if let Some(i) = v_new
            .iter()
            .position(|x| !x.is_finite() || x.abs() > RUNAWAY_SPEED)
        {
            return Err(diverged(format!("velocity component {i} = {}", v_new[i])));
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
                return Err(diverged(format!(
                    "wheel {i} spins at {spin:.4} rad/s, more than {SPIN_RUNAWAY_FACTOR} × \
                     (the motor's no-load speed {w0} rad/s + its axle's rolling rate + its \
                     link's rate) = {bound:.4} rad/s: the step is unstable for this \
                     configuration (a shorter control.physics_dt_s, a larger \
                     rover.wheel_spin_inertia_kg_m2 or a less cohesive soil may help)"
                )));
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
        Ok(())
    }

    fn body_outputs(&self, state: &RoverState, wheels: [WheelOutput; NUM_WHEELS]) -> RoverOutputs {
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
    fn evaluate_outputs(&self) -> RoverOutputs {
        self.evaluate_outputs_with(&[0.0; NUM_WHEELS])
    }

    fn evaluate_outputs_with(&self, u: &[f64; NUM_WHEELS]) -> RoverOutputs {
        let v = Vec7::from_column_slice(&self.state.velocity);
        let kin = self.kinematics(&self.state.pose, &v);
        // With the last step's stiffnesses while its contact sets still hold (they only set the
        // contact damping); if a wheel's contacts have changed, evaluate them.
        let known = self.jacobian.map(|c| c.normal_stiffness);
        let (_, mut wheels, _, contacts) =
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

/// Kinematics of every point at one state.
#[derive(Debug, Clone, Copy)]
struct Kinematics {
    main_com: PointKin,
    bogie_com: PointKin,
    axles: [PointKin; NUM_WHEELS],
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::terrain::TerrainConfig;

    fn rover_on(json: &str) -> Rover {
        let cfg: TerrainConfig = serde_json::from_str(json).unwrap();
        Rover::new(RoverConfig::default(), Arc::new(cfg.build(0).unwrap()), 0.0).unwrap()
    }

    /// D = ∂Q/∂v of the implicit system against a central finite difference of Q in v, at states
    /// that exercise driving, braking, the |v_t| < v_eps blend, backward rolling and two contacts.
    #[test]
    fn velocity_jacobian_matches_finite_differences() {
        let flat = r#"{"profile": {"family": "flat"}}"#;
        let ditch = r#"{"profile": {"family": "ditch", "start_m": 0.3, "depth_m": 0.1,
            "top_width_m": 0.6, "wall_angle_deg": 60}}"#;
        let states: [(&str, [f64; 7]); 5] = [
            // (vₙ = 0 is the kink of the no-adhesion unloading: the states press in or lift off.)
            (flat, [0.05, -0.001, 0.0, 0.0, 0.6, 0.6, 0.6]), // driving, slip ≈ 0.3
            (flat, [0.05, 0.0005, 0.0, 0.0, 0.2, 0.2, 0.2]), // braking, lifting off
            (flat, [0.0004, -0.001, 0.0, 0.0, 0.0, 0.0, 0.0]), // inside the blend
            (flat, [-0.05, -0.001, 0.01, 0.0, -0.6, -0.5, -0.6]), // backward
            (ditch, [0.03, -0.001, 0.0, 0.0, 1.0, 0.5, 0.5]), // front wheel against a wall
        ];
        for (k, (terrain, vel)) in states.iter().enumerate() {
            let mut rover = rover_on(terrain);
            if k == 4 {
                // Put the front wheel into the ditch corner.
                let mut s = *rover.state();
                s.pose.x_m = 0.3 + 0.6 - 0.5 - 0.1;
                s.pose.z_m -= 0.09;
                rover.set_state(s).unwrap();
            }
            let pose = rover.state().pose;
            let v = Vec7::from_column_slice(vel);
            let u = [1.0, 1.0, 1.0];
            let kin = rover.kinematics(&pose, &v);
            let (mut d, mut kq) = (Mat7::zeros(), Mat7::zeros());
            let (_, _, stiffness, _) =
                rover.forces(&kin, &pose, &v, &u, Some((&mut d, &mut kq)), None);
            // D holds the contact damping coefficient 2ζ√(k m_eff) fixed (k = ∂W/∂z of the base
            // evaluation), so the differences do too.
            let q_at = |v: &Vec7| {
                let kin = rover.kinematics(&pose, v);
                rover.forces(&kin, &pose, v, &u, None, Some(&stiffness)).0
            };
            // The velocity-product terms are not part of D (they are explicit): remove them by
            // differencing with the J̇v part evaluated at the base velocity.
            for j in 0..NUM_DOF {
                let h = 1e-7;
                let mut vp = v;
                let mut vm = v;
                vp[j] += h;
                vm[j] -= h;
                let col = (q_at(&vp) - q_at(&vm)) / (2.0 * h);
                // Subtract ∂(−m Jᵀ J̇ v)/∂v, which D leaves out on purpose (not stiff).
                let gyro = |v: &Vec7| {
                    let kin = rover.kinematics(&pose, v);
                    let mut g = Vec7::zeros();
                    let c = &rover.config;
                    for (point, mass) in [
                        (&kin.main_com, rover.geometry.main_mass),
                        (&kin.bogie_com, rover.geometry.bogie_mass),
                        (&kin.axles[0], c.wheel_mass_kg),
                        (&kin.axles[1], c.wheel_mass_kg),
                        (&kin.axles[2], c.wheel_mass_kg),
                    ] {
                        point.add_force(-mass * point.jdot_v, &mut g);
                    }
                    g
                };
                let col = col - (gyro(&vp) - gyro(&vm)) / (2.0 * h);
                let scale = d.column(j).norm().max(col.norm()).max(1e-3);
                let err = (d.column(j) - col).norm() / scale;
                assert!(err < 1e-3, "state {k}, column {j}: relative error {err}");
            }
        }
    }

    /// The sparse rank-one update gives nalgebra's `ger` bit for bit when x and y vanish outside
    /// the support (the same products and sums; the skipped ones would add zeros).
    #[test]
    fn sparse_rank_one_update_matches_nalgebra_bit_for_bit() {
        let mut seed = 0x2545_F491_4F6C_DD1D_u64;
        let mut next = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 200.0 - 100.0
        };
        for wheel in 0..=NUM_WHEELS {
            // A contact of each wheel, then a mass point (no spin).
            let spin = (wheel < NUM_WHEELS).then_some(IOMEGA + wheel);
            let support: Vec<usize> = (0..BODY).chain(spin).collect();
            for _ in 0..200 {
                let mut base = Mat7::zeros();
                base.iter_mut().for_each(|m| *m = next());
                let (mut x, mut y) = (Vec7::zeros(), Vec7::zeros());
                for &i in &support {
                    x[i] = next();
                    y[i] = next();
                }
                let alpha = next();
                let mut dense = base;
                dense.ger(alpha, &x, &y, 1.0);
                let mut sparse = base;
                ger_sparse(&mut sparse, alpha, &x, &y, spin);
                let bits = |m: &Mat7| m.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&dense), bits(&sparse), "wheel {wheel}");
            }
        }
    }

    /// The contact law's analytic partials in z, v_t and r ω against central differences of the
    /// law itself (damping coefficient fixed), in each of its regimes, away from their kinks.
    #[test]
    fn contact_partials_match_central_differences() {
        let rover = rover_on(r#"{"profile": {"family": "flat"}}"#);
        let model = &rover.models[0];
        let r = rover.config.wheel.radius_m;
        let eps = rover.config.slip_velocity_epsilon_m_s;
        let k = model.zero_slip_stiffness(0.01);
        // (z, v_t, r ω, v_n)
        let states = [
            (0.010, 0.05, 0.07, 0.0),       // driving
            (0.010, 0.05, 0.03, 0.0),       // braking
            (0.010, 0.0004, 0.0002, 0.0),   // inside the blend, at rest
            (0.010, -0.0003, 0.03, 0.0),    // inside the blend, spinning
            (0.010, -0.05, -0.06, 0.0),     // backwards
            (0.012, 0.05, 0.07, 0.004),     // lifting off: unloading
            (1.05 * r, 0.05, 0.07, -0.001), // beyond z = r (a wall)
            (0.008, 0.02, -0.01, 0.0),      // spinning against the motion (slip clamped)
        ];
        for (n, &(z, vt, rim, vn)) in states.iter().enumerate() {
            let (w, p, _) = rover.contact_law::<true>(model, z, vt, rim, vn, Some(k));
            let at = |z: f64, vt: f64, rim: f64| {
                let (w, _, _) = rover.contact_law::<false>(model, z, vt, rim, vn, Some(k));
                [w.normal_n, w.tangential_n, w.torque_nm / r]
            };
            let size = w.normal_n.abs() + w.tangential_n.abs() + w.torque_nm.abs() / r;
            let speed = vt.abs().max(rim.abs()).max(eps);
            let (hz, hv) = (1e-7 * r, 1e-6 * speed);
            for (x, (h, scale)) in [
                (hz, size / z.min(r)),
                (hv, size / speed),
                (hv, size / speed),
            ]
            .into_iter()
            .enumerate()
            {
                let shift = |d: f64| match x {
                    0 => at(z + d, vt, rim),
                    1 => at(z, vt + d, rim),
                    _ => at(z, vt, rim + d),
                };
                let (plus, minus) = (shift(h), shift(-h));
                let analytic = [p.normal[x], p.tangential[x], p.torque[x] / r];
                for q in 0..3 {
                    let numeric = (plus[q] - minus[q]) / (2.0 * h);
                    assert!(
                        (analytic[q] - numeric).abs() <= 1e-5 * scale + 1e-5 * numeric.abs(),
                        "state {n}, variable {x}, output {q}: {} vs {numeric}",
                        analytic[q]
                    );
                }
            }
        }
    }

    #[test]
    fn set_state_rejects_a_non_finite_energy_and_torque_bounds_reject_a_bad_wheel() {
        let mut rover = rover_on(r#"{"profile": {"family": "flat"}}"#);
        let mut s = *rover.state();
        s.energy.positive_j = f64::NAN;
        assert!(rover.set_state(s).is_err());
        assert!(rover.torque_bounds(3).is_none());
        assert_eq!(rover.torque_bounds(0), Some((-5.0, 5.0)));
        assert!(rover.reset(1e300).is_err());
    }
}
