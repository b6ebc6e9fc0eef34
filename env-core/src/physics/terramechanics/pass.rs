//! The quadrature pass: the stresses at eight nodes at a time (vector-compiled, AVX2 where the
//! CPU has it), the force integrals and their partials in one pass, and the zero-slip contact
//! stiffness table.

use super::{ContactForces, ForcePartials, SLIP_LIMIT, WongReece};
use crate::physics::fastmath::{self, F64x8};

/// Angles and kinematics of one contact, shared by every quadrature node.
#[derive(Debug, Clone, Copy)]
pub(super) struct ContactGeometry {
    pub(super) theta1: f64,
    pub(super) theta2: f64,
    pub(super) theta_m: f64,
    pub(super) cos_theta1: f64,
    pub(super) sin_theta1: f64,
    /// sin|θ2|.
    pub(super) sin_theta2: f64,
    /// θm/θ1 = a0 + a1 λ.
    pub(super) peak_share: f64,
    /// ρ = v/(rω), see the module docs.
    pub(super) velocity_ratio: f64,
    /// ∂ρ/∂λ (0 where ρ is capped).
    pub(super) velocity_ratio_dslip: f64,
    /// The sinkage exponent at this slip, n + n₁ |λ|.
    pub(super) exponent: f64,
    /// k = (k_c/b + k_φ) r^n at this slip, Pa.
    pub(super) stress_coefficient: f64,
    /// ∂n/∂λ = n₁ sgn λ (0 at λ = 0 and without slip-sinkage).
    pub(super) exponent_dslip: f64,
}

/// Intervals of the zero-slip stiffness table, uniform in √(z/r) on [0, 1].
pub(super) const STIFFNESS_INTERVALS: usize = 256;

/// A table of g(s) at [`STIFFNESS_INTERVALS`] intervals uniform in s = √(z/r) on [0, 1], with
/// g(0) = 0 (the zero-slip stiffness and resistance tables, both scaled to start linearly).
fn sqrt_grid_table(g: impl Fn(f64) -> f64) -> Box<[f64]> {
    (0..=STIFFNESS_INTERVALS)
        .map(|i| {
            if i == 0 {
                0.0
            } else {
                g(i as f64 / STIFFNESS_INTERVALS as f64)
            }
        })
        .collect()
}

/// A [`sqrt_grid_table`] interpolated linearly at s ∈ [0, 1].
fn sqrt_grid_interpolate(table: &[f64], s: f64) -> f64 {
    let x = s * STIFFNESS_INTERVALS as f64;
    let i = (x as usize).min(STIFFNESS_INTERVALS - 1);
    let f = x - i as f64;
    table[i] + f * (table[i + 1] - table[i])
}

/// The Janosi–Hanamoto shear of one contact on eight nodes (a plain method rather than a closure,
/// so that it inlines into the vector-compiled pass).
#[derive(Clone, Copy)]
pub(super) struct Shear {
    pub(super) r: f64,
    pub(super) theta1: f64,
    pub(super) sin1: f64,
    pub(super) rho: f64,
    pub(super) inv_shear_modulus: f64,
    pub(super) strength: F64x8,
}

impl Shear {
    /// (e^(−|j|/K), (1 − e^(−|j|/K)) sgn j, τ) at angles θ with sines sin θ.
    #[inline(always)]
    pub(super) fn at(&self, theta: F64x8, sin_t: F64x8) -> (F64x8, F64x8, F64x8) {
        let j = self.r * ((self.theta1 - theta) - self.rho * (self.sin1 - sin_t));
        let decay = fastmath::exp_neg(j.abs() * self.inv_shear_modulus);
        let mobilised = (1.0 - decay) * j.signum();
        (decay, mobilised, self.strength * mobilised)
    }
}

/// The instruction sets the quadrature pass is compiled for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Isa {
    Baseline,
    #[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
    Avx2,
}

impl Isa {
    pub(super) fn detect() -> Self {
        #[cfg(all(target_arch = "x86_64", not(feature = "baseline-pass")))]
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
pub(super) mod simd {
    use super::{ContactForces, ForcePartials, Isa, WongReece};

    #[target_feature(enable = "avx2")]
    fn avx2<const P: bool, const DIG: bool>(
        m: &WongReece,
        z: f64,
        slip: f64,
        dig: f64,
    ) -> (ContactForces, ForcePartials) {
        m.evaluate_inline::<P, DIG>(z, slip, dig)
    }

    #[inline]
    pub(in crate::physics::terramechanics) fn evaluate_avx2<const P: bool, const DIG: bool>(
        m: &WongReece,
        z: f64,
        slip: f64,
        dig: f64,
    ) -> (ContactForces, ForcePartials) {
        debug_assert_eq!(m.isa, Isa::Avx2);
        // `m.isa` is `Avx2` only when the CPU reported AVX2 (`Isa::detect`); the check is repeated
        // here (a cached atomic load) so that this function is sound on its own.
        if !std::arch::is_x86_feature_detected!("avx2") {
            return m.evaluate_inline::<P, DIG>(z, slip, dig);
        }
        // SAFETY: the CPU has AVX2 (checked just above).
        unsafe { avx2::<P, DIG>(m, z, slip, dig) }
    }
}

/// Nodes evaluated side by side in the quadrature loop (the width the compiler vectorises).
pub(super) const LANES: usize = 8;

impl WongReece {
    /// The quadrature pass, compiled for the widest vector instructions the CPU has (checked once,
    /// at construction). Every variant gives the same bits (see [`crate::physics::fastmath`]).
    /// With slip-sinkage the sinkage exponent is the one at the slip `dig` if given (held fixed:
    /// no ∂/∂λ through it), else at `slip`.
    #[inline]
    pub(super) fn evaluate<const PARTIALS: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
        dig: Option<f64>,
    ) -> (ContactForces, ForcePartials) {
        // Two monomorphisations, so that the pass without a digging slip is the one it was.
        match dig {
            None => self.evaluate_isa::<PARTIALS, false>(sinkage_m, slip, 0.0),
            Some(dig) => self.evaluate_isa::<PARTIALS, true>(sinkage_m, slip, dig),
        }
    }

    #[inline]
    fn evaluate_isa<const PARTIALS: bool, const DIG: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
        dig: f64,
    ) -> (ContactForces, ForcePartials) {
        #[cfg(target_arch = "x86_64")]
        match self.isa {
            Isa::Avx2 => return simd::evaluate_avx2::<PARTIALS, DIG>(self, sinkage_m, slip, dig),
            Isa::Baseline => {}
        }
        self.evaluate_inline::<PARTIALS, DIG>(sinkage_m, slip, dig)
    }

    /// The quadrature pass: forces, and their partials if `PARTIALS`.
    #[inline(always)]
    pub(super) fn evaluate_inline<const PARTIALS: bool, const DIG: bool>(
        &self,
        sinkage_m: f64,
        slip: f64,
        dig: f64,
    ) -> (ContactForces, ForcePartials) {
        // The exponent's own ∂/∂λ (slip-sinkage at the instantaneous slip) is a third variant:
        // it costs a logarithm per node, which the others must not pay.
        let exponent_slip = !DIG && self.soil.slip_sinkage_exponent != 0.0 && slip != 0.0;
        if exponent_slip {
            self.evaluate_with::<PARTIALS, false, DIG, true>(sinkage_m, slip, dig)
        } else if self.exponent_at(if DIG { dig } else { slip }).0 == 1.0 {
            self.evaluate_with::<PARTIALS, true, DIG, false>(sinkage_m, slip, dig)
        } else {
            self.evaluate_with::<PARTIALS, false, DIG, false>(sinkage_m, slip, dig)
        }
    }

    #[inline(always)]
    pub(super) fn evaluate_with<
        const PARTIALS: bool,
        const LINEAR: bool,
        const DIG: bool,
        const EXPONENT_SLIP: bool,
    >(
        &self,
        sinkage_m: f64,
        slip: f64,
        dig: f64,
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
        let g = self.geometry_at(z, slip, DIG.then_some(dig));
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
        let k = g.stress_coefficient;
        let n = g.exponent;
        // ∂σ/∂λ through the slip-dependent exponent: σ = (k_c/b + k_φ)(r depth)^n, so
        // ∂σ/∂n = σ ln(r depth), times ∂n/∂λ (only with slip-sinkage on).
        let dn_dslip = g.exponent_dslip;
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
                    let mut d_sigma = if LINEAR {
                        k * d_depth * positive
                    } else {
                        n * sigma
                            * d_depth
                            * positive
                            * depth.max(f64::MIN_POSITIVE).map(f64::recip)
                    };
                    if EXPONENT_SLIP && p == 1 {
                        let log_depth = (depth.max(f64::MIN_POSITIVE) * r).map(f64::ln);
                        d_sigma += dn_dslip * sigma * log_depth * positive;
                    }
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
            sqrt_grid_table(|s| {
                let dw_dz = self
                    .forces_and_partials_unchecked(s * s * r, 0.0)
                    .1
                    .normal_force_dz;
                dw_dz / scale(s)
            })
        });
        let s = (sinkage_m / r).clamp(0.0, 1.0).sqrt();
        if s == 0.0 {
            return 0.0;
        }
        sqrt_grid_interpolate(table, s) * scale(s)
    }

    /// The motion resistance at zero slip, R(z) = −DP(z, λ = 0), N, at sinkage z (clamped to
    /// [0, r]): the resistance of rolling a rut of depth z into virgin soil, which a wheel
    /// following in that rut does not pay again (see `physics::rover::ruts`). The table holds it at
    /// 256 intervals uniform in s = √(z/r) on [0, 1] from [`Self::forces_unchecked`]; the lookup
    /// interpolates linearly (within 1e-3 of the direct value, relative, from z = 0.01 r to r, and
    /// 1e-4 N below; tests). Built on the first call (one allocation); the rover builds it when it
    /// is constructed.
    pub fn zero_slip_resistance(&self, sinkage_m: f64) -> f64 {
        let r = self.wheel.radius_m;
        // R grows like z^(n+1) = s^(2n+2) r^(n+1): the table holds R/s^(2n+1), linear from 0.
        let power = 2.0 * self.soil.sinkage_exponent + 1.0;
        let table = self.resistance_table.get_or_init(|| {
            sqrt_grid_table(|s| {
                -self.forces_unchecked(s * s * r, 0.0).drawbar_pull_n / s.powf(power)
            })
        });
        let s = (sinkage_m / r).clamp(0.0, 1.0).sqrt();
        // n = 1 is both presets: s³ without powf.
        let scale = if power == 3.0 {
            s * s * s
        } else {
            s.powf(power)
        };
        sqrt_grid_interpolate(table, s) * scale
    }

    pub(super) fn geometry(&self, z: f64, slip: f64) -> ContactGeometry {
        self.geometry_at(z, slip, None)
    }

    /// [`Self::geometry`] with the sinkage exponent at the slip `dig` if given (and then no
    /// ∂n/∂λ), else at `slip`.
    #[inline(always)]
    pub(super) fn geometry_at(&self, z: f64, slip: f64, dig: Option<f64>) -> ContactGeometry {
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
        let (exponent, exponent_dslip) = match dig {
            Some(s) => (self.exponent_at(s).0, 0.0),
            None => self.exponent_at(slip),
        };
        let stress_coefficient = if self.soil.slip_sinkage_exponent == 0.0 {
            self.stress_coefficient
        } else {
            self.modulus * r.powf(exponent)
        };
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
            exponent,
            stress_coefficient,
            exponent_dslip,
        }
    }

    /// The sinkage exponent n + n₁ |λ| at slip λ (clamped to the model's slip range) and its
    /// derivative n₁ sgn λ (0 at λ = 0).
    #[inline(always)]
    pub(super) fn exponent_at(&self, slip: f64) -> (f64, f64) {
        let n1 = self.soil.slip_sinkage_exponent;
        if n1 == 0.0 {
            return (self.soil.sinkage_exponent, 0.0);
        }
        let s = slip.clamp(-SLIP_LIMIT, SLIP_LIMIT);
        let d = if s > 0.0 {
            n1
        } else if s < 0.0 {
            -n1
        } else {
            0.0
        };
        (self.soil.sinkage_exponent + n1 * s.abs(), d)
    }

    /// Wong–Reece normal stress σ(θ), Pa. `rear` selects the [θ2, θm) branch.
    #[inline]
    pub(super) fn normal_stress_at(
        &self,
        g: &ContactGeometry,
        theta: f64,
        cos_theta: f64,
        rear: bool,
    ) -> f64 {
        let cos_equiv = if rear {
            (g.theta1 - (theta - g.theta2) * (g.theta1 - g.theta_m) / (g.theta_m - g.theta2)).cos()
        } else {
            cos_theta
        };
        let depth = (cos_equiv - g.cos_theta1).max(0.0);
        let n = g.exponent;
        // n = 1 is both presets; skipping powf there halves the cost of a node.
        let shape = if n == 1.0 { depth } else { depth.powf(n) };
        g.stress_coefficient * shape
    }

    /// Janosi–Hanamoto shear stress τ(θ), Pa, given σ(θ).
    #[inline]
    pub(super) fn shear_stress_at(
        &self,
        g: &ContactGeometry,
        theta: f64,
        sin_theta: f64,
        sigma: f64,
    ) -> f64 {
        let r = self.wheel.radius_m;
        let j = r * ((g.theta1 - theta) - g.velocity_ratio * (g.sin_theta1 - sin_theta));
        let strength = self.soil.cohesion_pa + sigma * self.tan_phi;
        let mobilised = -(-j.abs() / self.soil.shear_modulus_m).exp_m1();
        strength * mobilised * j.signum()
    }
}
