//! The rover's state and outputs: pose, velocities, energy integrals, each wheel's contact outputs,
//! and the snapshot a step can be undone to (with the reused partials and their contact key).

use serde::{Deserialize, Serialize};

use super::{Mat7, NUM_DOF, NUM_WHEELS, Rover, RutTrail, SoilMemories};
use crate::error::{CoreError, Result};
use crate::physics::terrain::MAX_CONTACTS;

// Named only by the docs' links.
#[cfg(doc)]
use crate::physics::terrain::Terrain;

/// Pose of the rover: generalised positions.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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
#[serde(deny_unknown_fields)]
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
    /// Number of contact regions, with soil and with rock (0 = airborne).
    pub contacts: usize,
    /// How many of them are with rigid obstacles (docs/physics.md, “Rigid obstacles”). The slip,
    /// sinkage, entry and contact angles are the deepest soil contact's, or the deepest rock
    /// contact's (entry angle 0, sinkage its penetration) when the wheel touches rock alone.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub rock_contacts: usize,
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
#[serde(deny_unknown_fields)]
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

/// What [`Rover::snapshot`] saves: everything a step or a reset changes — the state, the
/// outputs, the brakes and the reused partials. Serialisable (the env's saved state carries it),
/// so a rover restored from it continues bit for bit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoverSnapshot {
    /// The dynamic state.
    pub state: RoverState,
    /// The outputs.
    pub outputs: RoverOutputs,
    /// Locked wheels.
    brakes: [bool; NUM_WHEELS],
    jacobian: Option<JacobianCache>,
    /// The ruts along the track (with `rover.ruts`; absent without).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    ruts: Option<RutTrail>,
    /// The soil's memory under each wheel (with slip-sinkage; absent without).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    memory: Option<SoilMemories>,
}

/// The stiff partials D, K and the contact stiffnesses of one evaluation, and their age.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct JacobianCache {
    pub(super) damping: Mat7,
    pub(super) stiffness: Mat7,
    /// ∂W/∂z per wheel and contact region, N/m.
    pub(super) normal_stiffness: Stiffnesses,
    /// The contact regions they were evaluated for.
    pub(super) contacts: ContactKey,
    /// Steps they have been used for.
    pub(super) age: usize,
}

pub(super) type Stiffnesses = [[f64; MAX_CONTACTS]; NUM_WHEELS];

/// Which contact regions each wheel has: their count, soil and normal direction. Reused partials
/// stay valid while it matches (see [`ContactKey::matches`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct ContactKey {
    pub(super) counts: [usize; NUM_WHEELS],
    pub(super) soils: [[usize; MAX_CONTACTS]; NUM_WHEELS],
    /// x component of each contact's unit normal (its tilt), dimensionless.
    pub(super) normal_x: [[f64; MAX_CONTACTS]; NUM_WHEELS],
    /// The same for the contacts with rigid obstacles.
    #[serde(default, skip_serializing_if = "all_zero")]
    pub(super) rock_counts: [usize; NUM_WHEELS],
    #[serde(default, skip_serializing_if = "all_zero_f")]
    pub(super) rock_normal_x: [[f64; MAX_CONTACTS]; NUM_WHEELS],
    /// Which soil contacts are in a rut, reloading compacted soil (their stiffness differs from
    /// virgin soil's by one to two orders of magnitude).
    #[serde(default, skip_serializing_if = "all_false")]
    pub(super) in_rut: [[bool; MAX_CONTACTS]; NUM_WHEELS],
    /// Which wheels' deepest contacts are on the elastic reload line of the soil's memory
    /// (slip-sinkage; the same difference in stiffness).
    #[serde(default, skip_serializing_if = "none_true")]
    pub(super) elastic: [bool; NUM_WHEELS],
}

// Without rigid obstacles the state serialises as it did before they existed.
fn is_zero(value: &usize) -> bool {
    *value == 0
}

fn all_zero(value: &[usize; NUM_WHEELS]) -> bool {
    value.iter().all(|&v| v == 0)
}

fn all_false(value: &[[bool; MAX_CONTACTS]; NUM_WHEELS]) -> bool {
    value.iter().flatten().all(|&v| !v)
}

fn none_true(value: &[bool; NUM_WHEELS]) -> bool {
    value.iter().all(|&v| !v)
}

fn all_zero_f(value: &[[f64; MAX_CONTACTS]; NUM_WHEELS]) -> bool {
    value.iter().flatten().all(|&v| v == 0.0)
}

impl ContactKey {
    /// The tilt change beyond which a contact is a different one (a wheel passing from a ditch's
    /// floor to its wall): 0.05 in the normal's x component, about 3°.
    pub(super) const TILT_TOLERANCE: f64 = 0.05;

    pub(super) fn matches(&self, other: &Self) -> bool {
        // On rock the friction's partials swing between sticking (μN/v_f) and sliding (≈ 0)
        // within a step: they are never reused while a wheel touches rock.
        self.counts == other.counts
            && self.soils == other.soils
            && self.rock_counts == other.rock_counts
            && self.rock_counts.iter().all(|&c| c == 0)
            && self.in_rut == other.in_rut
            && self.elastic == other.elastic
            && (0..NUM_WHEELS).all(|i| {
                (0..self.counts[i]).all(|k| {
                    (self.normal_x[i][k] - other.normal_x[i][k]).abs() <= Self::TILT_TOLERANCE
                }) && (0..self.rock_counts[i]).all(|k| {
                    (self.rock_normal_x[i][k] - other.rock_normal_x[i][k]).abs()
                        <= Self::TILT_TOLERANCE
                })
            })
    }
}

impl Rover {
    /// Replaces the state (e.g. to restore a snapshot). Checks that it is finite. The ruts are
    /// kept, their window moved to the new pose (a rover moved far from them finds virgin soil).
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
        // The wheels are somewhere else: the soil under them has not been pressed.
        self.memory = self.has_memory().then(SoilMemories::default);
        let (r, front_x) = (
            self.config.wheel.radius_m,
            self.axle_positions_at(&state.pose)[0][0],
        );
        if let Some(ruts) = self.ruts.as_mut() {
            ruts.follow(front_x, r);
        }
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
            ruts: self.ruts,
            memory: self.memory,
        }
    }

    /// Puts back a [`Self::snapshot`] taken from this rover (or from one of the same config on the
    /// same terrain): later steps are those that would have followed it.
    pub fn restore(&mut self, snapshot: RoverSnapshot) {
        self.state = snapshot.state;
        self.outputs = snapshot.outputs;
        self.brakes = snapshot.brakes;
        self.jacobian = snapshot.jacobian;
        self.ruts = snapshot.ruts;
        self.memory = snapshot.memory;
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
            numbers.extend(j.contacts.rock_normal_x.iter().flatten());
        }
        if let Some(bad) = numbers.iter().find(|v| !v.is_finite()) {
            return Err(CoreError::input(
                "state",
                format!("the rover state holds a non-finite number ({bad})"),
            ));
        }
        let soils = self.models.len();
        let bad_wheel = o.wheels.iter().any(|w| {
            w.contacts > 2 * MAX_CONTACTS
                || w.rock_contacts > MAX_CONTACTS
                || w.rock_contacts > w.contacts
                || w.contacts - w.rock_contacts > MAX_CONTACTS
                || w.soil_index >= soils
        });
        let bad_key = snapshot.jacobian.is_some_and(|j| {
            j.contacts.counts.iter().any(|&c| c > MAX_CONTACTS)
                || j.contacts.rock_counts.iter().any(|&c| c > MAX_CONTACTS)
                || j.contacts.soils.iter().flatten().any(|&k| k >= soils)
        });
        // Contacts with rock on a terrain that has none.
        let no_rock = self.terrain.bedrock().is_none()
            && (o.wheels.iter().any(|w| w.rock_contacts > 0)
                || snapshot
                    .jacobian
                    .is_some_and(|j| j.contacts.rock_counts.iter().any(|&c| c > 0)));
        if snapshot.ruts.is_some() != self.config.ruts {
            return Err(CoreError::input(
                "state",
                format!(
                    "the rover state {} ruts, but this rover has rover.ruts = {}",
                    if snapshot.ruts.is_some() {
                        "holds"
                    } else {
                        "holds no"
                    },
                    self.config.ruts
                ),
            ));
        }
        if snapshot.memory.is_some() != self.has_memory() {
            return Err(CoreError::input(
                "state",
                format!(
                    "the rover state {} soil memory, but this rover's soils {} slip-sinkage",
                    if snapshot.memory.is_some() {
                        "holds a"
                    } else {
                        "holds no"
                    },
                    if self.has_memory() { "have" } else { "have no" }
                ),
            ));
        }
        for (i, m) in snapshot.memory.iter().flatten().enumerate() {
            m.check(i, self.config.wheel.radius_m)?;
        }
        if let Some(ruts) = &snapshot.ruts {
            let front_x = self.axle_positions_at(&snapshot.state.pose)[0][0];
            ruts.check(self.config.wheel.radius_m, front_x)?;
        }
        if bad_wheel || bad_key || no_rock {
            return Err(CoreError::input(
                "state",
                format!(
                    "the rover state names a contact count above {MAX_CONTACTS} (soil or \
                     rock), a soil beyond this terrain's {soils}, or rock on a terrain without \
                     any"
                ),
            ));
        }
        Ok(())
    }
}
