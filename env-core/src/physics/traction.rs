//! The slip the terrain needs: the traction reference of the reward's slip term and of the
//! benchmark's slip-excess metric.
//!
//! # The needed slip
//! Slip is not waste in itself: a driven wheel on deformable soil makes drawbar pull only by
//! slipping, and a slope needs more pull than level ground. What a traction engineer calls wasted
//! is the slip *beyond* what the terrain needs. For one rover state, the needed slip λ_need is the
//! one slip that, shared by every wheel in contact, makes the drawbar pulls hold the rover in
//! quasi-static equilibrium along the direction of travel at its current loads:
//!
//! ```text
//!     Σᵢ [ DP(λ_need, Wᵢ; soilᵢ) cos αᵢ − Wᵢ sin αᵢ ] = 0
//! ```
//!
//! with Wᵢ the wheel's normal load (N), αᵢ the tilt of its contact normal from the vertical (rad,
//! positive when the wheel climbs), and DP(λ, W) the Wong–Reece drawbar pull of the wheel carrying
//! W at slip λ on the soil under it, at the static sinkage that carries W (docs/physics.md, “Wheel–soil model (Wong–Reece)”, the static
//! single-wheel problem). On a uniform slope of angle α this is Σ DP = m g sin α; on level ground
//! it is the slip at which the pull just overcomes the compaction resistance (0.14 for the
//! default wheel on `lunar-nominal`); the paper's 8° slope needs 0.37, a 12° slope 0.54.
//! Accelerating needs more than this quasi-static reference, so a spin-up shows as excess.
//!
//! Why not the slip of peak tractive efficiency DP·v/(T·ω)? On this soil that slip is 0.39 at
//! every load and grade: it would tolerate 2.7× the needed slip on level ground and penalise the
//! 0.54 that a 12° slope cannot do without (see the README's reward section and its plot).
//!
//! # The table
//! DP/W depends weakly on the load (within 10% from W₀/2 to 2 W₀ on `lunar-nominal`), so each soil
//! gets a table of the traction coefficient DP/W over [`TABLE_SLIPS`] slips in [−0.5, 0.98] and
//! [`TABLE_LOADS`] loads from W₀/4 to 4 W₀ (W₀ = m₀ g/3, a wheel's static share of the side's
//! weight), each entry one static sinkage solve at the simulator's quadrature; evaluations
//! interpolate linearly in slip and load (clamped at the table's ends). Building a table costs
//! [`TABLE_SLIPS`] × [`TABLE_LOADS`] solves (about 1.5 ms); an evaluation of λ_need costs a scan of
//! the slip grid (well under a microsecond) and allocates nothing.

use crate::error::{CoreError, Result};
use crate::physics::rover::{NUM_WHEELS, WheelOutput};
use crate::physics::terramechanics::WongReece;

/// Number of slips in a [`TractionTable`].
pub const TABLE_SLIPS: usize = 38;
/// Number of loads in a [`TractionTable`].
pub const TABLE_LOADS: usize = 7;
/// Lowest slip of the table.
pub const TABLE_SLIP_MIN: f64 = -0.5;
/// Slip step of the table (the highest slip is −0.5 + 37 × 0.04 = 0.98).
pub const TABLE_SLIP_STEP: f64 = 0.04;
/// The table's loads, as multiples of the static wheel load W₀.
pub const TABLE_LOAD_FACTORS: [f64; TABLE_LOADS] = [0.25, 0.5, 0.75, 1.0, 1.5, 2.5, 4.0];

/// The traction coefficient DP/W of one wheel on one soil, tabulated over slip and load.
#[derive(Debug, Clone, PartialEq)]
pub struct TractionTable {
    /// DP/W at (load k, slip j): `coefficient[k][j]`.
    coefficient: [[f64; TABLE_SLIPS]; TABLE_LOADS],
    /// W₀, N.
    static_load_n: f64,
}

impl TractionTable {
    /// Tabulates `model`'s drawbar pull per unit load at the static sinkage, around the static
    /// wheel load `static_load_n` (N, > 0). A load the soil cannot carry at some slip (the wheel
    /// would sink past its radius) takes the coefficient of the next lighter load.
    pub fn new(model: &WongReece, static_load_n: f64) -> Result<Self> {
        if !(static_load_n.is_finite() && static_load_n > 0.0) {
            return Err(CoreError::input(
                "static_load_n",
                format!("{static_load_n} N must be finite and > 0"),
            ));
        }
        let mut coefficient = [[0.0; TABLE_SLIPS]; TABLE_LOADS];
        #[allow(clippy::needless_range_loop)] // j indexes the inner arrays of every row
        for j in 0..TABLE_SLIPS {
            let slip = slip_at(j);
            let mut lighter: Option<f64> = None;
            for (k, factor) in TABLE_LOAD_FACTORS.iter().enumerate() {
                let load = factor * static_load_n;
                let c = match model.solve_sinkage(load, slip) {
                    Ok(sol) => sol.forces.drawbar_pull_n / load,
                    Err(CoreError::LoadExceedsCapacity { .. }) => match lighter {
                        Some(c) => c,
                        None => {
                            return Err(CoreError::config(
                                "terrain.soil",
                                format!(
                                    "the soil cannot carry a quarter of a wheel's static load \
                                     ({load:.2} N) at slip {slip:.2}"
                                ),
                            ));
                        }
                    },
                    Err(e) => return Err(e),
                };
                coefficient[k][j] = c;
                lighter = Some(c);
            }
        }
        Ok(Self {
            coefficient,
            static_load_n,
        })
    }

    /// W₀, N.
    pub fn static_load_n(&self) -> f64 {
        self.static_load_n
    }

    /// Interpolation position in the load axis of `load_n`: (row, weight of the next row).
    fn load_position(&self, load_n: f64) -> (usize, f64) {
        let factor = load_n / self.static_load_n;
        if factor <= TABLE_LOAD_FACTORS[0] {
            return (0, 0.0);
        }
        for k in 1..TABLE_LOADS {
            if factor <= TABLE_LOAD_FACTORS[k] {
                let lo = TABLE_LOAD_FACTORS[k - 1];
                return (k - 1, (factor - lo) / (TABLE_LOAD_FACTORS[k] - lo));
            }
        }
        (TABLE_LOADS - 2, 1.0)
    }

    /// DP/W at slip index `j` for a load position from [`Self::load_position`].
    fn coefficient_at(&self, (k, w): (usize, f64), j: usize) -> f64 {
        self.coefficient[k][j] * (1.0 - w) + self.coefficient[k + 1][j] * w
    }

    /// The drawbar pull (N) of the wheel carrying `load_n` (N, ≥ 0) at slip `slip`, interpolated
    /// in the table (slip and load clamped to its range; the pull scales with the load below it).
    pub fn drawbar_pull_n(&self, slip: f64, load_n: f64) -> f64 {
        let load_n = load_n.max(0.0);
        let pos = self.load_position(load_n);
        let x = ((slip - TABLE_SLIP_MIN) / TABLE_SLIP_STEP).clamp(0.0, (TABLE_SLIPS - 1) as f64);
        let j = (x.floor() as usize).min(TABLE_SLIPS - 2);
        let f = x - j as f64;
        load_n * (self.coefficient_at(pos, j) * (1.0 - f) + self.coefficient_at(pos, j + 1) * f)
    }
}

/// The slip of table index `j`.
fn slip_at(j: usize) -> f64 {
    TABLE_SLIP_MIN + j as f64 * TABLE_SLIP_STEP
}

/// The needed slip λ_need of the rover state described by `wheels` (see the module docs): the
/// common slip at which the wheels in contact, at their loads and contact tilts, hold the rover in
/// quasi-static equilibrium along x. `tables[s]` is the table of soil index `s` (a wheel's
/// `soil_index`). Clamped to the table's slip range: the lowest slip when the terrain needs
/// braking beyond it, the highest when no slip gives the pull needed. 0 with no wheel in contact.
pub fn needed_slip(tables: &[TractionTable], wheels: &[WheelOutput; NUM_WHEELS]) -> f64 {
    // Per wheel in contact: its table, its load position in it, and W cos α; the loads' components
    // W sin α along x sum to `resisting`.
    type Term<'a> = (&'a TractionTable, (usize, f64), f64);
    let mut terms: [Option<Term<'_>>; NUM_WHEELS] = [None; NUM_WHEELS];
    let mut resisting = 0.0;
    for (term, w) in terms.iter_mut().zip(wheels) {
        if w.contacts == 0 || w.normal_load_n <= 0.0 {
            continue;
        }
        let Some(table) = tables.get(w.soil_index).or_else(|| tables.first()) else {
            continue;
        };
        let (sin, cos) = w.contact_angle_rad.sin_cos();
        *term = Some((
            table,
            table.load_position(w.normal_load_n),
            w.normal_load_n * cos,
        ));
        resisting += w.normal_load_n * sin;
    }
    if terms.iter().all(Option::is_none) {
        return 0.0;
    }
    let balance = |j: usize| -> f64 {
        terms
            .iter()
            .flatten()
            .map(|(t, pos, w_cos)| w_cos * t.coefficient_at(*pos, j))
            .sum::<f64>()
            - resisting
    };
    let mut previous = balance(0);
    if previous >= 0.0 {
        return slip_at(0);
    }
    for j in 1..TABLE_SLIPS {
        let g = balance(j);
        if g >= 0.0 {
            // Linear interpolation between the two grid slips around the root.
            return slip_at(j - 1) + TABLE_SLIP_STEP * (-previous) / (g - previous);
        }
        previous = g;
    }
    slip_at(TABLE_SLIPS - 1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::soil::SoilPreset;
    use crate::physics::wheel::Wheel;

    fn model() -> WongReece {
        WongReece::fast(Wheel::default(), SoilPreset::LunarNominal.params()).unwrap()
    }

    /// W₀ of the default rover: 60 kg × 1.62 m/s² / 3.
    const W0: f64 = 32.4;

    #[test]
    fn the_table_reproduces_the_static_solve_at_its_nodes_and_between_them() {
        let m = model();
        let t = TractionTable::new(&m, W0).unwrap();
        // At a node: exact.
        let direct = m.solve_sinkage(W0, 0.3).unwrap().forces.drawbar_pull_n;
        assert!((t.drawbar_pull_n(0.3, W0) - direct).abs() < 1e-9 * W0);
        // Between nodes (slip and load): within 1% of the wheel's load.
        for &(slip, load) in &[(0.17, 27.0), (0.45, 40.0), (-0.22, 20.0), (0.83, 55.0)] {
            let direct = m.solve_sinkage(load, slip).unwrap().forces.drawbar_pull_n;
            let err = (t.drawbar_pull_n(slip, load) - direct).abs();
            assert!(err < 0.01 * load, "slip {slip}, load {load}: {err} N");
        }
    }

    fn wheel(load: f64, angle_deg: f64) -> WheelOutput {
        WheelOutput {
            normal_load_n: load,
            contact_angle_rad: angle_deg.to_radians(),
            contacts: 1,
            ..WheelOutput::default()
        }
    }

    #[test]
    fn the_needed_slip_balances_the_slope() {
        // On a uniform slope α with the loads W₀ cos α each, Σ DP(λ_need) = 3 W₀ sin α: solved
        // here by bisection on the direct static solve, against the table's answer. The values
        // are docs/physics.md, “The paper's experiments”'s: an 8° slope needs about 35% slip (0.368 here).
        let m = model();
        let tables = [TractionTable::new(&m, W0).unwrap()];
        for (deg, expected) in [(0.0, 0.144), (4.0, 0.243), (8.0, 0.368), (12.0, 0.537)] {
            let a = f64::to_radians(deg);
            let load = W0 * a.cos();
            let need = needed_slip(&tables, &[wheel(load, deg); 3]);
            let (mut lo, mut hi) = (-0.5, 0.98);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                let dp = m.solve_sinkage(load, mid).unwrap().forces.drawbar_pull_n;
                if 3.0 * dp >= 3.0 * W0 * a.sin() {
                    hi = mid;
                } else {
                    lo = mid;
                }
            }
            assert!(
                (need - lo).abs() < 0.005,
                "{deg}°: table {need}, direct {lo}"
            );
            assert!((need - expected).abs() < 0.005, "{deg}°: {need}");
        }
    }

    #[test]
    fn a_wheel_against_a_wall_raises_the_need_and_airborne_wheels_count_for_nothing() {
        let tables = [TractionTable::new(&model(), W0).unwrap()];
        let level = needed_slip(&tables, &[wheel(W0, 0.0); 3]);
        let climbing = needed_slip(&tables, &[wheel(W0, 20.0), wheel(W0, 0.0), wheel(W0, 0.0)]);
        assert!(climbing > level + 0.05, "{level} → {climbing}");
        // Downhill the terrain pushes: the need is a braking slip.
        assert!(needed_slip(&tables, &[wheel(W0, -8.0); 3]) < 0.0);
        // Too steep for any slip: the highest slip of the table.
        assert_eq!(needed_slip(&tables, &[wheel(W0, 30.0); 3]), 0.98);
        let airborne = WheelOutput::default();
        assert_eq!(needed_slip(&tables, &[airborne; 3]), 0.0);
        let two = needed_slip(&tables, &[wheel(W0, 0.0), airborne, wheel(W0, 0.0)]);
        assert!((two - level).abs() < 1e-12);
    }
}
