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
//! Step control: the linearisation can fail to hold over a step. A deep contact (tens of mm)
//! linearised inside the slip regularisation |v_t| < v_eps has partials of order W/v_eps that
//! reverse with v_t, and M − hD − h²K can come close to singular; one such step threw a rover
//! on soft soil (k_φ/20) from rest to 2.3 m/s. So a step is rejected when it diverges or when
//! ‖Δv‖_M exceeds [`STEP_AMPLIFICATION_LIMIT`] ‖M⁻¹ b‖_M, b the right-hand side above (the
//! explicit step's Δv; a dissipative, restoring linearisation only shrinks it), and is taken
//! as two half steps instead, each split again if rejected, to at most
//! [`MAX_STEP_HALVINGS`] halvings (at the shortest, an amplified step is taken; a divergence is
//! an error). The torques are held over the halves, and each half evaluates fresh partials. The
//! choice is a function of the state (with the partials it keeps, which its snapshot holds) and
//! the torques, so runs stay deterministic; an accepted step is the plain scheme's, bit for bit,
//! and a rejected one allocates nothing.
//!
//! # Energy (docs/physics.md, “Motors and energy”)
//! E⁺ = ∫ Σ max(uᵢ ωᵢ, 0) dt (motor mechanical output, no regeneration), E_abs = ∫ Σ |uᵢ ωᵢ| dt and
//! E_net = ∫ Σ uᵢ ωᵢ dt, integrated with the end-of-step ωᵢ (the implicit scheme's rates).

use std::sync::Arc;

use nalgebra::{SMatrix, SVector, Vector2};

use crate::error::{CoreError, Result};
use crate::physics::terrain::Terrain;
use crate::physics::terramechanics::WongReece;

mod config;
mod contact;
mod integrator;
mod kinematics;
mod memory;
mod placement;
mod ruts;
mod state;
#[cfg(test)]
mod tests;

pub(crate) use config::static_sinkage;
pub use config::{
    JACOBIAN_INTERVAL_DEFAULT, MAX_DIGGING_SINKAGE_RATIO, MAX_SOIL_SPIN_CHANGE_RAD_S,
    MAX_STEP_PER_MOTOR_TIME_CONSTANT, RoverConfig,
};
use kinematics::Geometry;
pub use memory::{SoilMemories, SoilMemory};
pub use ruts::{RUT_CELL_M, RUT_CELLS, RUT_LOOKAHEAD_M, RutTrail, max_rut_wheelbase_m};
use state::JacobianCache;
pub use state::{Energy, Pose, RoverOutputs, RoverSnapshot, RoverState, WheelOutput};

// Named only by the docs' links.
#[cfg(doc)]
use crate::physics::terrain::MAX_CONTACTS;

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
    /// The ruts along the track, with [`RoverConfig::ruts`].
    ruts: Option<RutTrail>,
    /// The soil's memory under each wheel, with slip-sinkage on any soil ([`Rover::memory`]).
    memory: Option<SoilMemories>,
    /// Physics steps the step control has split since the rover was built (a diagnostic, not
    /// part of the state; see [`Self::step`]).
    split_steps: u64,
}

/// The largest physics step accepted, s.
pub const MAX_PHYSICS_DT_S: f64 = 0.2;
const BOGIE_LIMIT_STIFFNESS_NM_RAD: f64 = 2000.0;
const BOGIE_LIMIT_DAMPING_NMS_RAD: f64 = 100.0;
/// A physics step whose velocity change exceeds this many times the explicit one (in the mass
/// metric) is split in two (see `Rover::integrate`). The shipped scenarios' steps stay below 2
/// (also under random torques); the steps that blow up reach hundreds.
pub const STEP_AMPLIFICATION_LIMIT: f64 = 8.0;
/// A rejected physics step is halved at most this many times (to h/64).
pub const MAX_STEP_HALVINGS: u32 = 6;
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
            if config.ruts {
                model.zero_slip_resistance(0.0);
            }
        }
        let load = config.side_mass_kg() * config.gravity_m_s2 / NUM_WHEELS as f64;
        let static_sinkage_m = static_sinkage(&models[0], load)?;
        for (i, model) in models.iter().enumerate() {
            config::check_digging_sinkage(model, load, i)?;
        }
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
            ruts: None,
            memory: None,
            split_steps: 0,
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

    /// Locks (true) or releases the wheels; a locked wheel's spin is held at zero.
    pub fn set_brakes(&mut self, brakes: [bool; NUM_WHEELS]) {
        self.brakes = brakes;
    }

    /// The ruts along the track (with [`RoverConfig::ruts`], else `None`).
    pub fn ruts(&self) -> Option<&RutTrail> {
        self.ruts.as_ref()
    }

    /// The soil's memory under each wheel (slip-sinkage: where it last yielded, see
    /// docs/physics.md, “Slip-sinkage”), present when a soil of the terrain has
    /// [`crate::physics::soil::SoilParams::slip_sinkage_exponent`] > 0.
    pub fn memory(&self) -> Option<&SoilMemories> {
        self.memory.as_ref()
    }

    /// Whether the rover keeps a soil memory: some soil of its terrain has slip-sinkage.
    fn has_memory(&self) -> bool {
        self.models
            .iter()
            .any(|m| m.soil().slip_sinkage_exponent > 0.0)
    }

    /// Static sinkage used to place the rover, m.
    pub fn static_sinkage_m(&self) -> f64 {
        self.static_sinkage_m
    }

    /// How many physics steps the step control has split into shorter ones since the rover was
    /// built (see [`Self::step`]): a diagnostic, not part of the state.
    pub fn split_steps(&self) -> u64 {
        self.split_steps
    }

    /// World positions of the front, middle and rear axles, m.
    pub fn axle_positions(&self) -> [[f64; 2]; NUM_WHEELS] {
        self.axle_positions_at(&self.state.pose)
    }

    /// Advances the state by one physics step of `dt_s` seconds with motor torques `torques_nm`
    /// (N·m, forward positive), each clamped to the motor's envelope at the wheel's current spin
    /// ([`Self::torque_bounds`]) and held over the step. On error the state is unchanged.
    ///
    /// Step control: a step whose linearly implicit solution diverges or is amplified more than
    /// [`STEP_AMPLIFICATION_LIMIT`] times over the explicit one is taken as two half steps (each
    /// split again if it has to be, down to dt/2^[`MAX_STEP_HALVINGS`]); see the module docs,
    /// “Integration”. [`Self::split_steps`] counts them.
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
}
