//! Rigid wheel on deformable soil: the Wong–Reece model (docs/physics.md, “Wheel–soil model (Wong–Reece)”).
//!
//! Angles are measured at the wheel axle from the downward contact normal, positive towards the
//! direction of travel: the soil is met at the entry angle θ1 > 0 and left at the exit angle
//! θ2 ≤ 0. Forces are in the local contact frame: `normal_force_n` along the contact normal
//! (pointing from the soil into the wheel), `drawbar_pull_n` along the tangent in the direction of
//! travel, and `soil_torque_nm` about the axle, positive when it opposes a forward (driving) spin.
//!
//! Equations (Wong & Reece 1967, J. Terramechanics 4(1) and 4(2); Wong, *Theory of Ground
//! Vehicles*, 4th ed., §2.4 and §4.3; Ishigami et al. 2007, J. Field Robotics 24(3)):
//! - θ1 = acos(1 − z/r), θ2 = −acos(1 − κ z/r), θm = (a0 + a1 λ) θ1;
//! - σ(θ) = k (cos θ − cos θ1)ⁿ on [θm, θ1] and
//!   σ(θ) = k (cos(θ1 − (θ − θ2)(θ1 − θm)/(θm − θ2)) − cos θ1)ⁿ on [θ2, θm), with
//!   k = (k_c/b + k_φ) rⁿ;
//! - τ(θ) = (c + σ tan φ)(1 − e^(−|j|/K)) sgn j, with the shear displacement
//!   j(θ) = r[(θ1 − θ) − ρ (sin θ1 − sin θ)], where ρ = v/(rω) is the wheel's velocity ratio:
//!   ρ = 1 − λ when driving (λ ≥ 0, the paper's eq. 3, docs/physics.md “Conventions” with λ = (rω − v)/(rω)) and ρ = 1/(1 + λ) when
//!   braking (λ < 0, λ = (rω − v)/v). Both branches give ρ = 1 and dρ/dλ = −1 at λ = 0, so the
//!   model is continuously differentiable through zero slip; a locked wheel (λ = −1) mobilises the
//!   full shear strength;
//! - W = r b ∫(σ cos θ + τ sin θ) dθ, DP = r b ∫(τ cos θ − σ sin θ) dθ, T = r² b ∫ τ dθ over
//!   [θ2, θ1].
//!
//! The integrals are evaluated by Gauss–Legendre quadrature on each of the two segments [θ2, θm]
//! and [θm, θ1], split at the kink of σ at θm. With n = 1 the integrand is smooth on each segment,
//! so the [`FAST_POINTS`]-point rule agrees with the converged integral ([`CONVERGED_POINTS`]) to
//! well under 1% over the operating box (proved by `tests/fast_path.rs`).

use std::sync::OnceLock;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result, check_range};
use crate::physics::quadrature::GaussLegendre;
use crate::physics::soil::SoilParams;
use crate::physics::wheel::Wheel;

mod pass;
mod sinkage;
#[cfg(test)]
mod tests;

use pass::{Isa, LANES};

/// Gauss–Legendre points per segment of the fast path used by the simulator.
pub const FAST_POINTS: usize = 8;
/// Gauss–Legendre points per segment of the converged reference evaluation.
pub const CONVERGED_POINTS: usize = 256;
/// Bound of the slip ratio's domain: λ ∈ [−1, 1] (docs/physics.md, “Conventions”).
pub const SLIP_LIMIT: f64 = 1.0;

/// Forces and contact angles of one wheel on the soil.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactForces {
    /// Normal load W carried by the soil, along the contact normal, N.
    pub normal_force_n: f64,
    /// Drawbar pull DP along the contact tangent (direction of travel), N.
    pub drawbar_pull_n: f64,
    /// Soil torque T about the axle, N·m; positive opposes a forward spin.
    pub soil_torque_nm: f64,
    /// Entry angle θ1, rad.
    pub entry_angle_rad: f64,
    /// Exit angle θ2 (≤ 0), rad.
    pub exit_angle_rad: f64,
    /// Angle of peak normal stress θm, rad.
    pub peak_stress_angle_rad: f64,
}

/// Solution of the static single-wheel problem: the sinkage that carries a load at a slip.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct StaticSolution {
    /// Sinkage z below the undeformed surface, m.
    pub sinkage_m: f64,
    /// Forces at that sinkage (its `normal_force_n` equals the load to solver tolerance).
    pub forces: ContactForces,
}

/// Partial derivatives of the forces of one wheel with respect to its sinkage z and slip λ (see
/// [`WongReece::forces_and_partials_unchecked`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ForcePartials {
    /// ∂W/∂z, N/m.
    pub normal_force_dz: f64,
    /// ∂DP/∂z, N/m.
    pub drawbar_pull_dz: f64,
    /// ∂T/∂z, N·m/m.
    pub soil_torque_dz: f64,
    /// ∂W/∂λ, N per unit slip.
    pub normal_force_dslip: f64,
    /// ∂DP/∂λ, N per unit slip.
    pub drawbar_pull_dslip: f64,
    /// ∂T/∂λ, N·m per unit slip.
    pub soil_torque_dslip: f64,
}

/// The Wong–Reece model of one wheel on one soil, with its quadrature rule built once.
#[derive(Debug, Clone)]
pub struct WongReece {
    wheel: Wheel,
    soil: SoilParams,
    /// k = (k_c/b + k_φ) rⁿ, Pa.
    stress_coefficient: f64,
    /// k_c/b + k_φ, N/m^(n+2) (for the slip-dependent exponent's k = (k_c/b + k_φ) r^n(λ)).
    modulus: f64,
    tan_phi: f64,
    rule: GaussLegendre,
    /// The rule's node fractions a = (1 + x)/2 ∈ (0, 1), padded to a multiple of [`LANES`] with
    /// zero-weight nodes at a = ½.
    fractions: Vec<f64>,
    /// The rule's weights, padded with zeros like `fractions`.
    weights: Vec<f64>,
    /// The vector instructions the quadrature pass uses (only x86-64 has a choice).
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    isa: Isa,
    /// ∂W/∂z at zero slip on a grid in √(z/r), built on first use
    /// ([`WongReece::zero_slip_stiffness`]).
    stiffness_table: OnceLock<Box<[f64]>>,
    /// −DP at zero slip on a grid in √(z/r), built on first use
    /// ([`WongReece::zero_slip_resistance`]).
    resistance_table: OnceLock<Box<[f64]>>,
}

impl WongReece {
    /// Builds the model with `points_per_segment` Gauss–Legendre points on each side of θm.
    /// Validates the wheel and the soil (errors name `wheel.*` / `soil.*`).
    pub fn new(wheel: Wheel, soil: SoilParams, points_per_segment: usize) -> Result<Self> {
        wheel.validate("wheel")?;
        soil.validate("soil")?;
        let modulus = soil.k_c / wheel.width_m + soil.k_phi;
        if modulus <= 0.0 {
            return Err(CoreError::config(
                "soil.k_c",
                format!(
                    "k_c/b + k_phi = {modulus} must be positive (k_c = {}, b = {} m, k_phi = {})",
                    soil.k_c, wheel.width_m, soil.k_phi
                ),
            ));
        }
        let rule = GaussLegendre::new(points_per_segment)?;
        let padded = rule.len().div_ceil(LANES) * LANES;
        let mut fractions = vec![0.5; padded];
        let mut weights = vec![0.0; padded];
        for (k, (x, w)) in rule.nodes().iter().zip(rule.weights()).enumerate() {
            fractions[k] = 0.5 * (1.0 + x);
            weights[k] = *w;
        }
        Ok(Self {
            wheel,
            soil,
            stress_coefficient: modulus * wheel.radius_m.powf(soil.sinkage_exponent),
            modulus,
            tan_phi: soil.friction_angle_rad().tan(),
            rule,
            fractions,
            weights,
            isa: Isa::detect(),
            stiffness_table: OnceLock::new(),
            resistance_table: OnceLock::new(),
        })
    }

    /// The fast model ([`FAST_POINTS`] per segment) used by the simulator.
    pub fn fast(wheel: Wheel, soil: SoilParams) -> Result<Self> {
        Self::new(wheel, soil, FAST_POINTS)
    }

    /// The converged reference model ([`CONVERGED_POINTS`] per segment).
    pub fn converged(wheel: Wheel, soil: SoilParams) -> Result<Self> {
        Self::new(wheel, soil, CONVERGED_POINTS)
    }

    /// The wheel.
    pub fn wheel(&self) -> &Wheel {
        &self.wheel
    }

    /// The soil.
    pub fn soil(&self) -> &SoilParams {
        &self.soil
    }

    /// Quadrature points per segment.
    pub fn points_per_segment(&self) -> usize {
        self.rule.len()
    }

    /// Checks a sinkage (m) and a slip ratio against the model's domain: z ∈ [0, r], λ ∈ [−1, 1].
    pub fn check_state(&self, sinkage_m: f64, slip: f64) -> Result<()> {
        let r = self.wheel.radius_m;
        if !(sinkage_m.is_finite() && (0.0..=r).contains(&sinkage_m)) {
            return Err(CoreError::input(
                "sinkage",
                format!("{sinkage_m} m is outside [0, r] = [0, {r}] m (must be finite)"),
            ));
        }
        check_slip(slip)
    }

    /// Wong–Reece forces at sinkage z (m) and slip λ, checking both first.
    pub fn forces(&self, sinkage_m: f64, slip: f64) -> Result<ContactForces> {
        self.check_state(sinkage_m, slip)?;
        Ok(self.forces_unchecked(sinkage_m, slip))
    }

    /// Wong–Reece forces without input checks, for hot loops whose inputs are valid by
    /// construction. Sinkage is clamped to [0, r] and slip to [−1, 1]; NaN inputs give NaN
    /// outputs. Allocates nothing. See [`Self::forces_and_partials_unchecked`] for the method.
    pub fn forces_unchecked(&self, sinkage_m: f64, slip: f64) -> ContactForces {
        self.evaluate::<false>(sinkage_m, slip, None).0
    }

    /// The forces of [`Self::forces_unchecked`] and their partial derivatives with respect to the
    /// sinkage and the slip, in one quadrature pass, bit for bit the same forces.
    ///
    /// The partials are the exact derivatives of the quadrature sum (not of the converged
    /// integral): with θ_k = θm + a_k(θ1 − θm) on the front segment and θ2 + a_k(θm − θ2) on the
    /// rear one, ∂/∂p [h Σ w_k g(θ_k; p)] = ∂h/∂p Σ w_k g + h Σ w_k (∂g/∂θ ∂θ_k/∂p + ∂g/∂p), with
    /// ∂θ1/∂z = 1/(r sin θ1), ∂θ2/∂z = −κ/(r sin|θ2|), ∂θm/∂z = (a0 + a1 λ) ∂θ1/∂z,
    /// ∂θm/∂λ = a1 θ1 and ∂ρ/∂λ = −1 (driving) or −1/(1 + λ)² (braking); the shear mobilisation's
    /// derivative is d[(1 − e^(−|j|/K)) sgn j]/dj = e^(−|j|/K)/K. They agree with central
    /// differences of the forces to 1e-5 of the forces' size (tests; the differences' own error). Zero at z = 0 and beyond the clamps (one-sided at z = r and λ = ±1).
    ///
    /// The rear σ needs no cosine of its own: the rear node at fraction 1 − a_k maps to the angle
    /// θm + a_k(θ1 − θm), the front node k's, so both share cos θ_k. The sines and cosines are
    /// the polynomials of [`crate::physics::fastmath`] (error below 1e-13 on [−π/2, π/2]).
    pub fn forces_and_partials_unchecked(
        &self,
        sinkage_m: f64,
        slip: f64,
    ) -> (ContactForces, ForcePartials) {
        self.evaluate::<true>(sinkage_m, slip, None)
    }

    /// [`Self::forces_and_partials_unchecked`] (or, without `PARTIALS`, the forces alone, the
    /// partials zero) with slip-sinkage's exponent taken at the slip `dig`, held fixed, rather
    /// than at `slip` (n = n + n₁ |dig|, no ∂/∂λ through it): the rover's law, whose digging
    /// slip is a state that follows the slip as the rim turns ([`crate::physics::rover`]).
    /// Without slip-sinkage (n₁ = 0) the same bits as the others.
    pub fn forces_digging_unchecked<const PARTIALS: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
        dig: f64,
    ) -> (ContactForces, ForcePartials) {
        self.evaluate::<PARTIALS>(sinkage_m, slip, Some(dig))
    }

    /// Normal and shear stress (σ, τ) in Pa at angle θ (rad) for sinkage z (m) and slip λ, for
    /// plotting and tests. Zero outside [θ2, θ1].
    pub fn stresses(&self, sinkage_m: f64, slip: f64, theta: f64) -> Result<(f64, f64)> {
        self.check_state(sinkage_m, slip)?;
        if sinkage_m <= 0.0 {
            return Ok((0.0, 0.0));
        }
        let g = self.geometry(sinkage_m, slip);
        if !(g.theta2..=g.theta1).contains(&theta) {
            return Ok((0.0, 0.0));
        }
        let (sin_t, cos_t) = theta.sin_cos();
        let sigma = self.normal_stress_at(&g, theta, cos_t, theta < g.theta_m);
        Ok((sigma, self.shear_stress_at(&g, theta, sin_t, sigma)))
    }

    /// [`Self::forces`] over paired slices, in parallel (rayon's global pool). Every input is
    /// checked before any is evaluated; the first bad one (lowest index) is reported with its index.
    pub fn forces_many(&self, sinkage_m: &[f64], slip: &[f64]) -> Result<Vec<ContactForces>> {
        check_same_len(sinkage_m.len(), slip.len(), "slip")?;
        for (i, (&z, &s)) in sinkage_m.iter().zip(slip).enumerate() {
            self.check_state(z, s).map_err(|e| e.at_index(i))?;
        }
        Ok(sinkage_m
            .par_iter()
            .zip(slip)
            .with_min_len(512)
            .map(|(&z, &s)| self.forces_unchecked(z, s))
            .collect())
    }

    /// [`Self::solve_sinkage`] over paired slices, in parallel; one result per element, in order.
    pub fn solve_sinkage_many(
        &self,
        load_n: &[f64],
        slip: &[f64],
    ) -> Result<Vec<Result<StaticSolution>>> {
        check_same_len(load_n.len(), slip.len(), "slip")?;
        Ok(load_n
            .par_iter()
            .zip(slip)
            .with_min_len(64)
            .map(|(&w, &s)| self.solve_sinkage(w, s))
            .collect())
    }
}

fn check_slip(slip: f64) -> Result<()> {
    if slip.is_finite() && (-SLIP_LIMIT..=SLIP_LIMIT).contains(&slip) {
        Ok(())
    } else {
        Err(CoreError::input(
            "slip",
            format!("{slip} is outside the slip ratio's domain [-1, 1] (must be finite)"),
        ))
    }
}

fn check_same_len(first: usize, second: usize, second_name: &'static str) -> Result<()> {
    if first == second {
        Ok(())
    } else {
        Err(CoreError::input(
            second_name,
            format!("has {second} elements but the first argument has {first}"),
        ))
    }
}

/// Options of the wheel–soil model as a config section.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerramechanicsConfig {
    /// Gauss–Legendre points on each of the two segments of the contact (dimensionless). Default
    /// [`FAST_POINTS`] = 8. Allowed [2, 1024].
    pub quadrature_points: usize,
}

impl Default for TerramechanicsConfig {
    fn default() -> Self {
        Self {
            quadrature_points: FAST_POINTS,
        }
    }
}

impl TerramechanicsConfig {
    /// Checks the fields, naming them with the prefix `path`.
    pub fn validate(&self, path: &str) -> Result<()> {
        check_range(
            &format!("{path}.quadrature_points"),
            self.quadrature_points as f64,
            2.0,
            true,
            GaussLegendre::MAX_POINTS as f64,
            true,
        )
    }
}
