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
use crate::physics::fastmath::{self, F64x8};
use crate::physics::quadrature::GaussLegendre;
use crate::physics::soil::SoilParams;
use crate::physics::wheel::Wheel;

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

/// Angles and kinematics of one contact, shared by every quadrature node.
#[derive(Debug, Clone, Copy)]
struct ContactGeometry {
    theta1: f64,
    theta2: f64,
    theta_m: f64,
    cos_theta1: f64,
    sin_theta1: f64,
    /// sin|θ2|.
    sin_theta2: f64,
    /// θm/θ1 = a0 + a1 λ.
    peak_share: f64,
    /// ρ = v/(rω), see the module docs.
    velocity_ratio: f64,
    /// ∂ρ/∂λ (0 where ρ is capped).
    velocity_ratio_dslip: f64,
}

/// The Wong–Reece model of one wheel on one soil, with its quadrature rule built once.
#[derive(Debug, Clone)]
pub struct WongReece {
    wheel: Wheel,
    soil: SoilParams,
    /// k = (k_c/b + k_φ) rⁿ, Pa.
    stress_coefficient: f64,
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
}

/// Intervals of the zero-slip stiffness table, uniform in √(z/r) on [0, 1].
const STIFFNESS_INTERVALS: usize = 256;

/// The Janosi–Hanamoto shear of one contact on eight nodes (a plain method rather than a closure,
/// so that it inlines into the vector-compiled pass).
#[derive(Clone, Copy)]
struct Shear {
    r: f64,
    theta1: f64,
    sin1: f64,
    rho: f64,
    inv_shear_modulus: f64,
    strength: F64x8,
}

impl Shear {
    /// (e^(−|j|/K), (1 − e^(−|j|/K)) sgn j, τ) at angles θ with sines sin θ.
    #[inline(always)]
    fn at(&self, theta: F64x8, sin_t: F64x8) -> (F64x8, F64x8, F64x8) {
        let j = self.r * ((self.theta1 - theta) - self.rho * (self.sin1 - sin_t));
        let decay = fastmath::exp_neg(j.abs() * self.inv_shear_modulus);
        let mobilised = (1.0 - decay) * j.signum();
        (decay, mobilised, self.strength * mobilised)
    }
}

/// The instruction sets the quadrature pass is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Isa {
    Baseline,
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2,
}

impl Isa {
    fn detect() -> Self {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                return Isa::Avx2;
            }
        }
        Isa::Baseline
    }
}

/// The quadrature pass compiled with AVX2 enabled (AVX-512 was measured no faster: the pass is
/// bound by its dependency chains, not by the vector width). Calling a function compiled for
/// instructions the CPU lacks is undefined behaviour, hence `unsafe`: [`WongReece::new`] only
/// selects it after `is_x86_feature_detected!` found AVX2.
#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod simd {
    use super::{ContactForces, ForcePartials, Isa, WongReece};

    #[target_feature(enable = "avx2")]
    fn avx2<const P: bool>(m: &WongReece, z: f64, slip: f64) -> (ContactForces, ForcePartials) {
        m.evaluate_inline::<P>(z, slip)
    }

    #[inline]
    pub(super) fn evaluate_avx2<const P: bool>(
        m: &WongReece,
        z: f64,
        slip: f64,
    ) -> (ContactForces, ForcePartials) {
        debug_assert_eq!(m.isa, Isa::Avx2);
        // `m.isa` is `Avx2` only when the CPU reported AVX2 (`Isa::detect`); the check is repeated
        // here (a cached atomic load) so that this function is sound on its own.
        if !std::arch::is_x86_feature_detected!("avx2") {
            return m.evaluate_inline::<P>(z, slip);
        }
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { avx2::<P>(m, z, slip) }
    }
}

/// Nodes evaluated side by side in the quadrature loop (the width the compiler vectorises).
const LANES: usize = 8;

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
            tan_phi: soil.friction_angle_rad().tan(),
            rule,
            fractions,
            weights,
            isa: Isa::detect(),
            stiffness_table: OnceLock::new(),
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
        self.evaluate::<false>(sinkage_m, slip).0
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
        self.evaluate::<true>(sinkage_m, slip)
    }

    /// The quadrature pass, compiled for the widest vector instructions the CPU has (checked once,
    /// at construction). Every variant gives the same bits (see [`crate::physics::fastmath`]).
    #[inline]
    fn evaluate<const PARTIALS: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
    ) -> (ContactForces, ForcePartials) {
        #[cfg(target_arch = "x86_64")]
        match self.isa {
            Isa::Avx2 => return simd::evaluate_avx2::<PARTIALS>(self, sinkage_m, slip),
            Isa::Baseline => {}
        }
        self.evaluate_inline::<PARTIALS>(sinkage_m, slip)
    }

    /// The quadrature pass: forces, and their partials if `PARTIALS`.
    #[inline(always)]
    fn evaluate_inline<const PARTIALS: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
    ) -> (ContactForces, ForcePartials) {
        if self.soil.sinkage_exponent == 1.0 {
            self.evaluate_with::<PARTIALS, true>(sinkage_m, slip)
        } else {
            self.evaluate_with::<PARTIALS, false>(sinkage_m, slip)
        }
    }

    #[inline(always)]
    fn evaluate_with<const PARTIALS: bool, const LINEAR: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
    ) -> (ContactForces, ForcePartials) {
        let r = self.wheel.radius_m;
        let in_range = (0.0..=r).contains(&sinkage_m);
        let z = sinkage_m.clamp(0.0, r);
        let slip_in_range = (-SLIP_LIMIT..=SLIP_LIMIT).contains(&slip);
        let slip = slip.clamp(-SLIP_LIMIT, SLIP_LIMIT);
        if z <= 0.0 {
            // No penetration: no contact. (The peak-angle fraction is still reported as 0 rad.)
            return (ContactForces::default(), ForcePartials::default());
        }
        let g = self.geometry(z, slip);
        let soil = &self.soil;
        // ∂/∂z and ∂/∂λ of the geometry ([0] = z, [1] = λ).
        let d_theta1_dz = if g.sin_theta1 > 0.0 {
            1.0 / (r * g.sin_theta1)
        } else {
            0.0
        };
        let d_theta2_dz = if g.sin_theta2 > 0.0 {
            -soil.rebound_ratio / (r * g.sin_theta2)
        } else {
            0.0
        };
        let d_theta1 = [d_theta1_dz, 0.0];
        let d_theta2 = [d_theta2_dz, 0.0];
        let d_theta_m = [g.peak_share * d_theta1_dz, soil.a1 * g.theta1];
        let d_cos1 = [-1.0 / r, 0.0];
        let d_sin1 = [g.cos_theta1 * d_theta1_dz, 0.0];
        let d_rho = [0.0, g.velocity_ratio_dslip];

        let (theta1, theta2, theta_m) = (g.theta1, g.theta2, g.theta_m);
        let (cos1, sin1, rho) = (g.cos_theta1, g.sin_theta1, g.velocity_ratio);
        let k = self.stress_coefficient;
        let n = soil.sinkage_exponent;
        let tan_phi = self.tan_phi;
        let cohesion = soil.cohesion_pa;
        let inv_shear_modulus = 1.0 / soil.shear_modulus_m;
        let front_span = theta1 - theta_m;
        let rear_span = theta_m - theta2;

        // Segment half-widths h = (θ1 − θm)/2, (θm − θ2)/2 and their partials; a segment of no
        // width contributes nothing. They scale the weights, so the lanes accumulate finished
        // sums, Σ w (h_f g_f + h_r g_r) and Σ w (∂h_f g_f + h_f ∂g_f + ∂h_r g_r + h_r ∂g_r): nine
        // accumulators, few enough to stay in registers.
        let halves = [(0.5 * front_span).max(0.0), (0.5 * rear_span).max(0.0)];
        let d_half = |p: usize| {
            let front = if halves[0] > 0.0 {
                0.5 * (d_theta1[p] - d_theta_m[p])
            } else {
                0.0
            };
            let rear = if halves[1] > 0.0 {
                0.5 * (d_theta_m[p] - d_theta2[p])
            } else {
                0.0
            };
            [front, rear]
        };
        let d_halves = [d_half(0), d_half(1)];
        let zero = F64x8::splat(0.0);
        let mut sums = [zero; 3];
        let mut d_sums = [[zero; 3]; 2];
        for (fracs, weights) in self
            .fractions
            .chunks_exact(LANES)
            .zip(self.weights.chunks_exact(LANES))
        {
            let (a, w) = (F64x8::from_slice(fracs), F64x8::from_slice(weights));
            let theta_f = theta_m + a * front_span;
            let theta_r = theta2 + (1.0 - a) * rear_span;
            let (sin_f, cos_f) = fastmath::sin_cos(theta_f);
            let (sin_r, cos_r) = fastmath::sin_cos(theta_r);
            // σ at the front node; the rear node at 1 − a has the same (see above).
            let depth = cos_f - cos1;
            let positive = depth.positive_step();
            let shape = if LINEAR {
                depth.max(0.0)
            } else {
                depth.map(|d| if d > 0.0 { d.powf(n) } else { 0.0 })
            };
            let sigma = k * shape;
            let strength = cohesion + sigma * tan_phi;
            let shear = Shear {
                r,
                theta1,
                sin1,
                rho,
                inv_shear_modulus,
                strength,
            };
            let sides = [
                (sin_f, cos_f, shear.at(theta_f, sin_f)),
                (sin_r, cos_r, shear.at(theta_r, sin_r)),
            ];
            // The integrands g_W = σ cos θ + τ sin θ, g_DP = τ cos θ − σ sin θ, g_T = τ. (Written
            // out rather than with `array::map`, whose closure the compiler may leave out of line,
            // compiled without the pass's vector instructions.)
            let integrands =
                |(sin_t, cos_t, (_, _, tau)): (F64x8, F64x8, (F64x8, F64x8, F64x8))| {
                    [
                        sigma * cos_t + tau * sin_t,
                        tau * cos_t - sigma * sin_t,
                        tau,
                    ]
                };
            let g = [integrands(sides[0]), integrands(sides[1])];
            let wh = [w * halves[0], w * halves[1]];
            for (q, acc) in sums.iter_mut().enumerate() {
                *acc += wh[0] * g[0][q] + wh[1] * g[1][q];
            }
            if PARTIALS {
                for (p, d_sum) in d_sums.iter_mut().enumerate() {
                    let d_theta_front = d_theta_m[p] + a * (d_theta1[p] - d_theta_m[p]);
                    let d_depth = -(sin_f * d_theta_front) - d_cos1[p];
                    let d_sigma = if LINEAR {
                        k * d_depth * positive
                    } else {
                        n * sigma
                            * d_depth
                            * positive
                            * depth.max(f64::MIN_POSITIVE).map(f64::recip)
                    };
                    let d_strength = tan_phi * d_sigma;
                    let d_thetas = [
                        d_theta_front,
                        d_theta2[p] + (1.0 - a) * (d_theta_m[p] - d_theta2[p]),
                    ];
                    // ∂j/∂p = r(∂θ1 − ρ ∂sin θ1 − ∂ρ (sin θ1 − sin θ)) − r ∂θ (1 − ρ cos θ).
                    let dj_fixed = r * (d_theta1[p] - rho * d_sin1[p]);
                    for side in 0..2 {
                        let (sin_t, cos_t, (decay, mobilised, _)) = sides[side];
                        let (dtheta, gs) = (d_thetas[side], g[side]);
                        let wdh = w * d_halves[p][side];
                        let dj = dj_fixed
                            - (r * d_rho[p]) * (sin1 - sin_t)
                            - r * dtheta * (1.0 - rho * cos_t);
                        let dtau =
                            d_strength * mobilised + strength * decay * inv_shear_modulus * dj;
                        // ∂g_W = ∂σ cos θ + ∂τ sin θ + ∂θ g_DP; ∂g_DP = ∂τ cos θ − ∂σ sin θ − ∂θ g_W.
                        let dg = [
                            d_sigma * cos_t + dtau * sin_t + dtheta * gs[1],
                            dtau * cos_t - d_sigma * sin_t - dtheta * gs[0],
                            dtau,
                        ];
                        for q in 0..3 {
                            d_sum[q] += wh[side] * dg[q] + wdh * gs[q];
                        }
                    }
                }
            }
        }
        let value = [sums[0].sum(), sums[1].sum(), sums[2].sum()];
        let rb = r * self.wheel.width_m;
        let scale = [rb, rb, r * rb];
        let forces = ContactForces {
            normal_force_n: scale[0] * value[0],
            drawbar_pull_n: scale[1] * value[1],
            soil_torque_nm: scale[2] * value[2],
            entry_angle_rad: theta1,
            exit_angle_rad: theta2,
            peak_stress_angle_rad: theta_m,
        };
        if !PARTIALS {
            return (forces, ForcePartials::default());
        }
        let d_sum = |p: usize| [d_sums[p][0].sum(), d_sums[p][1].sum(), d_sums[p][2].sum()];
        let d_value = [d_sum(0), d_sum(1)];
        // Beyond the clamps the forces no longer change.
        let (kz, ks) = (
            if in_range { 1.0 } else { 0.0 },
            if slip_in_range { 1.0 } else { 0.0 },
        );
        let partials = ForcePartials {
            normal_force_dz: kz * scale[0] * d_value[0][0],
            drawbar_pull_dz: kz * scale[1] * d_value[0][1],
            soil_torque_dz: kz * scale[2] * d_value[0][2],
            normal_force_dslip: ks * scale[0] * d_value[1][0],
            drawbar_pull_dslip: ks * scale[1] * d_value[1][1],
            soil_torque_dslip: ks * scale[2] * d_value[1][2],
        };
        (forces, partials)
    }

    /// The contact stiffness ∂W/∂z at zero slip, N/m, at sinkage z (clamped to [0, r]): the
    /// stiffness of the rover's normal contact damping. Near z = 0, W grows like z^(n+½), so ∂W/∂z
    /// behaves like s^(2n−1) in s = √(z/r); the table holds g(s) = (∂W/∂z)/s^(2n−2), which starts
    /// linearly from g(0) = 0, at 256 intervals uniform in s on [0, 1], from the analytic ∂W/∂z
    /// of [`Self::forces_and_partials_unchecked`]; the lookup interpolates g linearly and
    /// multiplies by s^(2n−2) (for n = 1 the table is ∂W/∂z itself; for n < 1, with s floored at
    /// 1e-3). Within 1e-4 of the direct value from z = 1e-6 r to r for n ∈ {0.8, 1, 1.3}
    /// (tests); 0 at z = 0. The table is built on the first call (one allocation, ≈ 50 µs on the
    /// fast rule); the rover builds it when it is constructed.
    pub fn zero_slip_stiffness(&self, sinkage_m: f64) -> f64 {
        let r = self.wheel.radius_m;
        let power = 2.0 * self.soil.sinkage_exponent - 2.0;
        let scale = |s: f64| {
            if power == 0.0 {
                1.0
            } else {
                s.max(if power < 0.0 { 1e-3 } else { 0.0 }).powf(power)
            }
        };
        let table = self.stiffness_table.get_or_init(|| {
            (0..=STIFFNESS_INTERVALS)
                .map(|i| {
                    let s = i as f64 / STIFFNESS_INTERVALS as f64;
                    let dw_dz = self
                        .forces_and_partials_unchecked(s * s * r, 0.0)
                        .1
                        .normal_force_dz;
                    if i == 0 { 0.0 } else { dw_dz / scale(s) }
                })
                .collect()
        });
        let s = (sinkage_m / r).clamp(0.0, 1.0).sqrt();
        if s == 0.0 {
            return 0.0;
        }
        let x = s * STIFFNESS_INTERVALS as f64;
        let i = (x as usize).min(STIFFNESS_INTERVALS - 1);
        let f = x - i as f64;
        (table[i] + f * (table[i + 1] - table[i])) * scale(s)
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

    fn geometry(&self, z: f64, slip: f64) -> ContactGeometry {
        let r = self.wheel.radius_m;
        let cos_theta1 = 1.0 - z / r;
        let theta1 = cos_theta1.acos();
        let cos_theta2 = 1.0 - self.soil.rebound_ratio * z / r;
        let theta2 = -cos_theta2.acos();
        // ρ = v/(rω); the braking branch is capped where 1 + λ → 0 (locked wheel): ρ = 1e12 already
        // saturates the shear mobilisation 1 − e^(−|j|/K) to 1 at every node.
        let (velocity_ratio, velocity_ratio_dslip) = if slip >= 0.0 {
            (1.0 - slip, -1.0)
        } else if 1.0 + slip > 1e-12 {
            (1.0 / (1.0 + slip), -1.0 / ((1.0 + slip) * (1.0 + slip)))
        } else {
            (1.0 / 1e-12, 0.0)
        };
        let peak_share = self.soil.a0 + self.soil.a1 * slip;
        ContactGeometry {
            theta1,
            theta2,
            theta_m: peak_share * theta1,
            cos_theta1,
            sin_theta1: (1.0 - cos_theta1 * cos_theta1).max(0.0).sqrt(),
            sin_theta2: (1.0 - cos_theta2 * cos_theta2).max(0.0).sqrt(),
            peak_share,
            velocity_ratio,
            velocity_ratio_dslip,
        }
    }

    /// Wong–Reece normal stress σ(θ), Pa. `rear` selects the [θ2, θm) branch.
    #[inline]
    fn normal_stress_at(&self, g: &ContactGeometry, theta: f64, cos_theta: f64, rear: bool) -> f64 {
        let cos_equiv = if rear {
            (g.theta1 - (theta - g.theta2) * (g.theta1 - g.theta_m) / (g.theta_m - g.theta2)).cos()
        } else {
            cos_theta
        };
        let depth = (cos_equiv - g.cos_theta1).max(0.0);
        let n = self.soil.sinkage_exponent;
        // n = 1 is both presets; skipping powf there halves the cost of a node.
        let shape = if n == 1.0 { depth } else { depth.powf(n) };
        self.stress_coefficient * shape
    }

    /// Janosi–Hanamoto shear stress τ(θ), Pa, given σ(θ).
    #[inline]
    fn shear_stress_at(&self, g: &ContactGeometry, theta: f64, sin_theta: f64, sigma: f64) -> f64 {
        let r = self.wheel.radius_m;
        let j = r * ((g.theta1 - theta) - g.velocity_ratio * (g.sin_theta1 - sin_theta));
        let strength = self.soil.cohesion_pa + sigma * self.tan_phi;
        let mobilised = -(-j.abs() / self.soil.shear_modulus_m).exp_m1();
        strength * mobilised * j.signum()
    }

    /// Solves the static single-wheel problem: the sinkage z ∈ (0, r] whose normal force equals
    /// `load_n` (N) at slip λ, by Brent's bracketed root find on [0, r] (W(0) = 0 and W grows with
    /// z). Errors: a negative or non-finite load or slip ([`CoreError::InvalidInput`]); a load above
    /// what z = r carries ([`CoreError::LoadExceedsCapacity`]).
    pub fn solve_sinkage(&self, load_n: f64, slip: f64) -> Result<StaticSolution> {
        if !(load_n.is_finite() && load_n >= 0.0) {
            return Err(CoreError::input(
                "load",
                format!("{load_n} N must be finite and non-negative"),
            ));
        }
        check_slip(slip)?;
        let r = self.wheel.radius_m;
        if load_n == 0.0 {
            return Ok(StaticSolution::default());
        }
        let at_full = self.forces_unchecked(r, slip);
        if at_full.normal_force_n < load_n {
            return Err(CoreError::LoadExceedsCapacity {
                load_n,
                slip,
                capacity_n: at_full.normal_force_n,
            });
        }
        let sinkage_m = brent(
            |z| self.forces_unchecked(z, slip).normal_force_n - load_n,
            0.0,
            r,
            -load_n,
            at_full.normal_force_n - load_n,
            1e-13 * r,
        )?;
        Ok(StaticSolution {
            sinkage_m,
            forces: self.forces_unchecked(sinkage_m, slip),
        })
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

/// Brent's method (Brent 1973, *Algorithms for Minimization without Derivatives*, ch. 4; the
/// `zbrent` form of *Numerical Recipes* §9.3) for f(x) = 0 on [a, b] with f(a)·f(b) ≤ 0.
fn brent(
    f: impl Fn(f64) -> f64,
    mut a: f64,
    mut b: f64,
    mut fa: f64,
    mut fb: f64,
    xtol: f64,
) -> Result<f64> {
    const MAX_ITER: usize = 200;
    if fa == 0.0 {
        return Ok(a);
    }
    if fb == 0.0 {
        return Ok(b);
    }
    let (mut c, mut fc) = (b, fb);
    let (mut d, mut e) = (b - a, b - a);
    for _ in 0..MAX_ITER {
        if (fb > 0.0) == (fc > 0.0) {
            c = a;
            fc = fa;
            d = b - a;
            e = d;
        }
        if fc.abs() < fb.abs() {
            a = b;
            b = c;
            c = a;
            fa = fb;
            fb = fc;
            fc = fa;
        }
        let tol = 2.0 * f64::EPSILON * b.abs() + 0.5 * xtol;
        let m = 0.5 * (c - b);
        if m.abs() <= tol || fb == 0.0 {
            return Ok(b);
        }
        if e.abs() >= tol && fa.abs() > fb.abs() {
            // Inverse quadratic interpolation, or the secant step when only two points differ.
            let s = fb / fa;
            let (mut p, mut q) = if a == c {
                (2.0 * m * s, 1.0 - s)
            } else {
                let q = fa / fc;
                let rr = fb / fc;
                (
                    s * (2.0 * m * q * (q - rr) - (b - a) * (rr - 1.0)),
                    (q - 1.0) * (rr - 1.0) * (s - 1.0),
                )
            };
            if p > 0.0 {
                q = -q;
            }
            p = p.abs();
            if 2.0 * p < (3.0 * m * q - (tol * q).abs()).min((e * q).abs()) {
                e = d;
                d = p / q;
            } else {
                d = m;
                e = d;
            }
        } else {
            d = m;
            e = d;
        }
        a = b;
        fa = fb;
        b += if d.abs() > tol { d } else { tol.copysign(m) };
        fb = f(b);
    }
    Err(CoreError::NoConvergence {
        solver: "Brent sinkage solve",
        iterations: MAX_ITER,
    })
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

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// The quadrature as first written: libm `sin_cos`/`cos`/`exp_m1`, the rear σ from its own
    /// cosine, node by node. The reference of the vectorised pass.
    fn forces_libm(m: &WongReece, z: f64, slip: f64) -> ContactForces {
        let g = m.geometry(z, slip);
        let (mut sum_w, mut sum_dp, mut sum_t) = (0.0, 0.0, 0.0);
        for (lo, hi, rear) in [(g.theta2, g.theta_m, true), (g.theta_m, g.theta1, false)] {
            let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
            if half <= 0.0 {
                continue;
            }
            let (mut w_acc, mut dp_acc, mut t_acc) = (0.0, 0.0, 0.0);
            for (x, wt) in m.rule.nodes().iter().zip(m.rule.weights()) {
                let theta = mid + half * x;
                let (sin_t, cos_t) = theta.sin_cos();
                let sigma = m.normal_stress_at(&g, theta, cos_t, rear);
                let tau = m.shear_stress_at(&g, theta, sin_t, sigma);
                w_acc += wt * (sigma * cos_t + tau * sin_t);
                dp_acc += wt * (tau * cos_t - sigma * sin_t);
                t_acc += wt * tau;
            }
            sum_w += half * w_acc;
            sum_dp += half * dp_acc;
            sum_t += half * t_acc;
        }
        let (r, rb) = (m.wheel.radius_m, m.wheel.radius_m * m.wheel.width_m);
        ContactForces {
            normal_force_n: rb * sum_w,
            drawbar_pull_n: rb * sum_dp,
            soil_torque_nm: r * rb * sum_t,
            entry_angle_rad: g.theta1,
            exit_angle_rad: g.theta2,
            peak_stress_angle_rad: g.theta_m,
        }
    }

    fn any_model() -> impl Strategy<Value = WongReece> {
        (
            prop::sample::select(crate::physics::soil::SoilPreset::ALL.to_vec()),
            prop::bool::ANY,
            0.05f64..=0.5,
            0.05f64..=0.5,
            prop::sample::select(vec![1.0, 0.8, 1.3]),
            prop::sample::select(vec![4usize, 8, 13]),
        )
            .prop_map(|(preset, rebound, radius_m, width_m, n, points)| {
                let mut soil = preset.params();
                soil.rebound_ratio = if rebound { 0.9 } else { 0.0 };
                soil.sinkage_exponent = n;
                WongReece::new(Wheel { radius_m, width_m }, soil, points).unwrap()
            })
    }

    /// The AVX2 build of the pass gives the same bits as the baseline build (no fused
    /// multiply-adds, the same operation order).
    #[test]
    #[cfg(target_arch = "x86_64")]
    fn every_instruction_set_gives_the_same_bits() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        for preset in crate::physics::soil::SoilPreset::ALL {
            let mut soil = preset.params();
            soil.rebound_ratio = 0.9;
            let m = WongReece::fast(Wheel::default(), soil).unwrap();
            for i in 0..200 {
                let z = m.wheel.radius_m * (i as f64 + 0.5) / 200.0;
                let slip = -1.0 + 2.0 * ((i * 37) % 200) as f64 / 199.0;
                assert_eq!(
                    m.evaluate_inline::<true>(z, slip),
                    simd::evaluate_avx2::<true>(&m, z, slip),
                    "z {z}, slip {slip}"
                );
            }
        }
    }

    #[test]
    fn zero_slip_stiffness_table_matches_the_direct_partial() {
        for preset in crate::physics::soil::SoilPreset::ALL {
            for n in [1.0, 0.8, 1.3] {
                for rebound in [0.0, 0.9] {
                    let mut soil = preset.params();
                    soil.sinkage_exponent = n;
                    soil.rebound_ratio = rebound;
                    let m = WongReece::fast(Wheel::default(), soil).unwrap();
                    let r = m.wheel.radius_m;
                    for i in 0..=1200 {
                        // z from 1e-6 r to r, log-spaced.
                        let z = r * 10f64.powf(-6.0 + 6.0 * i as f64 / 1200.0);
                        let direct = m.forces_and_partials_unchecked(z, 0.0).1.normal_force_dz;
                        let table = m.zero_slip_stiffness(z);
                        assert!(
                            (table - direct).abs() <= 1e-4 * direct.abs(),
                            "{preset:?} n {n} κ {rebound} z {z}: {table} vs {direct}"
                        );
                    }
                }
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]

        /// The vectorised pass computes the same sums as the node-by-node libm one: the only
        /// difference is the polynomial sin/cos/exp (< 1e-13), so they agree to 1e-10 of the
        /// gross size r b k r⁰ … (here: of |W| + |DP| + |T|/r, at least 1e-12 N).
        #[test]
        fn fast_pass_matches_the_libm_quadrature(
            m in any_model(), z_frac in 1e-4f64..=1.0, slip in -1.0f64..=1.0,
        ) {
            let z = z_frac * m.wheel.radius_m;
            let a = m.forces_unchecked(z, slip);
            let b = forces_libm(&m, z, slip);
            let size = b.normal_force_n.abs() + b.drawbar_pull_n.abs()
                + b.soil_torque_nm.abs() / m.wheel.radius_m + 1e-12;
            for (x, y) in [
                (a.normal_force_n, b.normal_force_n),
                (a.drawbar_pull_n, b.drawbar_pull_n),
                (a.soil_torque_nm / m.wheel.radius_m, b.soil_torque_nm / m.wheel.radius_m),
            ] {
                prop_assert!((x - y).abs() <= 1e-10 * size, "{x} vs {y} (z {z}, slip {slip})");
            }
            prop_assert_eq!(a, m.forces_and_partials_unchecked(z, slip).0);
        }

        /// The analytic partials agree with central differences of the same quadrature
        /// (step 1e-6 of the variable's range; agreement to 1e-5 of the gross size per unit).
        #[test]
        fn partials_match_central_differences(
            m in any_model(), z_frac in 0.01f64..=0.95, slip in -0.97f64..=0.97,
        ) {
            let r = m.wheel.radius_m;
            let z = z_frac * r;
            let (f, p) = m.forces_and_partials_unchecked(z, slip);
            let triple = |c: ContactForces| [c.normal_force_n, c.drawbar_pull_n, c.soil_torque_nm / r];
            let (hz, hs) = (1e-6 * r, 1e-6);
            let dz = |k: usize| {
                (triple(m.forces_unchecked(z + hz, slip))[k]
                    - triple(m.forces_unchecked(z - hz, slip))[k]) / (2.0 * hz)
            };
            let ds = |k: usize| {
                (triple(m.forces_unchecked(z, slip + hs))[k]
                    - triple(m.forces_unchecked(z, slip - hs))[k]) / (2.0 * hs)
            };
            let size = triple(f).iter().map(|x| x.abs()).sum::<f64>() + 1e-9;
            let analytic_z = [p.normal_force_dz, p.drawbar_pull_dz, p.soil_torque_dz / r];
            let analytic_s = [p.normal_force_dslip, p.drawbar_pull_dslip, p.soil_torque_dslip / r];
            for k in 0..3 {
                let (a, n) = (analytic_z[k], dz(k));
                prop_assert!((a - n).abs() <= 1e-5 * size / z + 1e-6 * n.abs(),
                    "d/dz [{k}]: {a} vs {n} (z {z}, slip {slip})");
                let (a, n) = (analytic_s[k], ds(k));
                prop_assert!((a - n).abs() <= 1e-5 * size + 1e-6 * n.abs(),
                    "d/dslip [{k}]: {a} vs {n} (z {z}, slip {slip})");
            }
        }
    }

    fn model() -> WongReece {
        WongReece::converged(Wheel::default(), SoilParams::default()).unwrap()
    }

    #[test]
    fn no_sinkage_no_force() {
        assert_eq!(model().forces(0.0, 0.3).unwrap(), ContactForces::default());
    }

    #[test]
    fn continuous_through_zero_slip() {
        // Both branches of ρ(λ) give ρ = 1 and dρ/dλ = −1 at λ = 0, so the forces' one-sided
        // difference quotients agree to O(h).
        let m = model();
        let h = 1e-6;
        let (lo, mid, hi) = (
            m.forces(0.02, -h).unwrap(),
            m.forces(0.02, 0.0).unwrap(),
            m.forces(0.02, h).unwrap(),
        );
        for (a, b, c) in [
            (lo.soil_torque_nm, mid.soil_torque_nm, hi.soil_torque_nm),
            (lo.drawbar_pull_n, mid.drawbar_pull_n, hi.drawbar_pull_n),
        ] {
            let left = (b - a) / h;
            let right = (c - b) / h;
            assert!(
                (left - right).abs() <= 1e-3 * left.abs().max(1.0),
                "{left} vs {right}"
            );
        }
    }

    #[test]
    fn locked_wheel_mobilises_full_shear() {
        // At λ = −1, |j| → ∞ away from θ1, so τ = −(c + σ tan φ): T = −r²b∫(c + σ tan φ)dθ.
        let m = model();
        let z = 0.02;
        let f = m.forces(z, -1.0).unwrap();
        let g = m.geometry(z, -1.0);
        let soil = m.soil();
        let r = m.wheel().radius_m;
        let b = m.wheel().width_m;
        let rule = GaussLegendre::new(256).unwrap();
        let strength = |t: f64, rear: bool| {
            soil.cohesion_pa + m.normal_stress_at(&g, t, t.cos(), rear) * m.tan_phi
        };
        let expected = -r
            * r
            * b
            * (rule.integrate(g.theta2, g.theta_m, |t| strength(t, true))
                + rule.integrate(g.theta_m, g.theta1, |t| strength(t, false)));
        assert!((f.soil_torque_nm - expected).abs() < 1e-3 * expected.abs());
    }

    #[test]
    fn out_of_domain_inputs_are_named() {
        let m = model();
        let e = m.forces(f64::NAN, 0.1).unwrap_err().to_string();
        assert!(e.contains("`sinkage`"), "{e}");
        let e = m.forces(0.01, 1.5).unwrap_err().to_string();
        assert!(e.contains("`slip`"), "{e}");
        let e = m.solve_sinkage(-1.0, 0.1).unwrap_err().to_string();
        assert!(e.contains("`load`"), "{e}");
    }

    #[test]
    fn overload_is_an_error_not_a_panic() {
        let err = model().solve_sinkage(1e6, 0.2).unwrap_err();
        match err {
            CoreError::LoadExceedsCapacity { capacity_n, .. } => assert!(capacity_n < 1e6),
            other => panic!("unexpected {other:?}"),
        }
    }

    #[test]
    fn brent_finds_a_cubic_root() {
        let f = |x: f64| x * x * x - 2.0;
        let root = brent(f, 0.0, 2.0, f(0.0), f(2.0), 1e-14).unwrap();
        assert!((root - 2f64.cbrt()).abs() < 1e-13);
    }
}
