//! The ruts the wheels leave in the soil (multipass, docs/physics.md “Ruts and multipass”): the
//! deepest penetration any wheel made at each point of the track, on a 1 cm grid that travels
//! with the rover, and the contact law of a wheel that drives in a rut.
//!
//! # Model
//! A wheel whose soil contact has penetration z at the contact point x compacts the soil down to
//! the rim there: the rut depth d(x′) of the grid nodes x′ within one cell of the way x went in
//! the step becomes max(d, z − (r − √(r² − u²))), u the node's distance from that way (the rim's
//! depth at x′). The rut is reset with the episode and kept in the rover's snapshot (so in the
//! env's saved state).
//!
//! A wheel is *in a rut* of depth d when the soil on both sides of its contact point, 3 cm ahead
//! and 3 cm behind, has been compacted: d = min(d(x + 3 cm), d(x − 3 cm)) (the lead wheel, with
//! virgin soil ahead of it, is never in its own rut; the following wheels are in the lead
//! wheel's). Its contact then follows Wong's repetitive-loading picture (Wong, *Theory of Ground
//! Vehicles*, 4th ed., §2.4.3; Bekker, *Introduction to Terrain–Vehicle Systems*, 1969):
//!
//! - **below the rut's depth** (z < d) the soil reloads elastically: the Wong–Reece forces at d,
//!   scaled by s = max(0, 1 − (d − z)/δ), with the rebound depth δ = p(d)/k_e from the Bekker
//!   pressure p(d) = (k_c/b + k_φ) dⁿ and the soil's elastic reload stiffness k_e
//!   ([`crate::physics::soil::SoilParams::reload_stiffness_pa_m`]; Chrono's SCM `elastic_K`); the
//!   wheel sinks back into the rut and stops a rebound depth short of its floor's compaction;
//! - **beyond it** (z ≥ d) the soil is virgin again below d: the Wong–Reece forces at z;
//! - **in both**, the soil above d has already been compacted, so the wheel does not pay its
//!   compaction resistance again (Bekker's multipass: a wheel following in the rut of one that
//!   carried the same load makes no new rut): the drawbar pull gains the resistance of rolling
//!   a rut of depth d, R(d) = −DP(d, λ = 0), the Wong–Reece motion resistance at zero slip
//!   ([`crate::physics::terramechanics::WongReece::zero_slip_resistance`]; Bekker's closed form
//!   b (k_c/b + k_φ) d^(n+1)/(n + 1) is 30–50% larger at 6–12 mm on the default soil and would leave a free
//!   wheel in its rut with a forward pull). It is mirrored with the contact for backward motion
//!   and blended through rest with it (so a wheel at rest feels none). In the rut a wheel at
//!   zero slip carrying the load that made the rut rolls free: DP = 0.
//!
//! The rut depth is held fixed within a step (its partials in the pose are not taken: the rut is
//! state, like the soil's profile). A step records the soil contacts it evaluated along the whole
//! way each contact point travelled in the step, so the rut has no gaps whatever the step. The
//! window holds [`RUT_CELLS`] cells, 5.12 m, and moves with the front axle (both ways): from
//! r + 5 cm ahead of it back over the wheelbase and the track behind the rear wheel (3.9 m with
//! the default rover); soil that leaves the window is forgotten (a rover reversing more than
//! that, or coming back to its old track, meets it as virgin soil).

use serde::{Deserialize, Serialize};

use super::NUM_WHEELS;
use super::memory::SoilMark;
use crate::error::{CoreError, Result};
use crate::physics::terrain::{COORDINATE_LIMIT_M, MAX_CONTACTS};

/// Grid spacing of the rut, m.
pub const RUT_CELL_M: f64 = 0.01;
/// Cells the rut's window holds.
pub const RUT_CELLS: usize = 512;
/// How far ahead of and behind its contact point a wheel looks for compacted soil, m. Three cells:
/// a wheel's own marks reach one cell beyond the way its contact point came, so it cannot see
/// them.
pub const RUT_LOOKAHEAD_M: f64 = 0.03;
/// Depths below this, m, are no rut (a rim grazing the soil at a node).
const MIN_RUT_M: f64 = 1e-9;

/// Cells the window keeps ahead of the front axle for wheels of radius `r_m`: the front wheel's
/// farthest contact point (r ahead) and its lookahead, and two cells of slack.
fn ahead_cells(r_m: f64) -> i64 {
    ((r_m + RUT_LOOKAHEAD_M) / RUT_CELL_M).ceil() as i64 + 2
}

/// The longest wheelbase (front to rear axle), m, whose ruts the window holds for wheels of
/// radius `r_m`: the rear wheel's farthest contact point (r behind) and its look-back must be
/// inside it too. 4.72 m for the default 0.15 m wheels.
pub fn max_rut_wheelbase_m(r_m: f64) -> f64 {
    RUT_CELLS as f64 * RUT_CELL_M - 2.0 * (r_m + RUT_LOOKAHEAD_M) - 4.0 * RUT_CELL_M
}

/// Where each soil contact of an evaluation was: (contact point x, penetration) per wheel and
/// contact, the first `counts[wheel]` of them; what the step records in the ruts. Also each
/// wheel's deepest contact on a soil with slip-sinkage, what the step records in the soil's
/// memory ([`super::memory`]).
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct RutMarks {
    pub(super) contacts: [[(f64, f64); MAX_CONTACTS]; NUM_WHEELS],
    pub(super) counts: [usize; NUM_WHEELS],
    pub(super) soil: [Option<SoilMark>; NUM_WHEELS],
}

/// ⌊x⌋ as an integer, for |x| well inside the i64 range (coordinates are bounded by
/// `COORDINATE_LIMIT_M`): the cast truncates toward zero, one less for a negative non-integer.
/// (`f64::floor` is a libm call on baseline x86-64, a tenth of the rut's cost.)
#[inline]
fn floor_i64(x: f64) -> i64 {
    let t = x as i64;
    if (t as f64) > x { t - 1 } else { t }
}

/// The rut's grid: a ring of [`RUT_CELLS`] depths over the absolute cells
/// `origin .. origin + RUT_CELLS` (cell i covers x = i·[`RUT_CELL_M`]; its depth is at slot
/// i mod [`RUT_CELLS`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RutTrail {
    origin: i64,
    depth: [f64; RUT_CELLS],
}

impl Default for RutTrail {
    fn default() -> Self {
        Self {
            origin: 0,
            depth: [0.0; RUT_CELLS],
        }
    }
}

/// The serialised form: the window's first cell and its depths in cell order, m.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RutTrailData {
    origin: i64,
    depth_m: Vec<f64>,
}

/// How far (cells) a saved rut's window may be from where the rover's front axle puts it: the
/// window follows the axle at the start of each step, so it lags a step's travel (at most a few
/// cells at the motors' speeds).
const ORIGIN_SLACK_CELLS: i64 = 64;

/// The largest |origin| a window on the terrain's coordinates can have.
const MAX_ORIGIN: i64 = (COORDINATE_LIMIT_M / RUT_CELL_M) as i64 + 2 * RUT_CELLS as i64;

impl Serialize for RutTrail {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        let depth_m = (0..RUT_CELLS as i64)
            .map(|k| self.depth[self.slot(self.origin + k)])
            .collect();
        RutTrailData {
            origin: self.origin,
            depth_m,
        }
        .serialize(s)
    }
}

impl<'de> Deserialize<'de> for RutTrail {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let data = RutTrailData::deserialize(d)?;
        if data.depth_m.len() != RUT_CELLS {
            return Err(serde::de::Error::custom(format!(
                "a rut holds {RUT_CELLS} depths, not {}",
                data.depth_m.len()
            )));
        }
        if data.origin.unsigned_abs() > MAX_ORIGIN as u64 {
            return Err(serde::de::Error::custom(format!(
                "a rut's origin cell {} is beyond the terrain's coordinates",
                data.origin
            )));
        }
        let mut trail = RutTrail {
            origin: data.origin,
            depth: [0.0; RUT_CELLS],
        };
        for (k, v) in data.depth_m.into_iter().enumerate() {
            let slot = trail.slot(data.origin + k as i64);
            trail.depth[slot] = v;
        }
        Ok(trail)
    }
}

impl RutTrail {
    fn slot(&self, cell: i64) -> usize {
        cell.rem_euclid(RUT_CELLS as i64) as usize
    }

    fn cell(x_m: f64) -> i64 {
        floor_i64(x_m / RUT_CELL_M)
    }

    /// The window's first cell for a rover with its front axle at `front_x_m` and wheels of
    /// radius `r_m`.
    fn origin_for(front_x_m: f64, r_m: f64) -> i64 {
        Self::cell(front_x_m) + ahead_cells(r_m) - RUT_CELLS as i64 + 1
    }

    fn in_window(&self, cell: i64) -> bool {
        (self.origin..self.origin + RUT_CELLS as i64).contains(&cell)
    }

    /// Virgin soil everywhere (the depth of every cell 0).
    pub fn is_virgin(&self) -> bool {
        self.depth.iter().all(|&d| d == 0.0)
    }

    /// Virgin soil, with the window placed for a rover whose front axle is at `front_x_m`.
    pub(super) fn clear(&mut self, front_x_m: f64, r_m: f64) {
        *self = Self::default();
        self.origin = Self::origin_for(front_x_m, r_m);
    }

    /// Moves the window with the front axle at `front_x_m` (either way); the cells it leaves are
    /// forgotten, and those it takes in are virgin.
    pub(super) fn follow(&mut self, front_x_m: f64, r_m: f64) {
        let origin = Self::origin_for(front_x_m, r_m);
        let shift = origin - self.origin;
        if shift.unsigned_abs() >= RUT_CELLS as u64 {
            self.depth = [0.0; RUT_CELLS];
        } else {
            // The cells left behind (moving forward) or ahead (moving back) give their slots to
            // the cells coming in at the other end.
            let leaving = if shift > 0 {
                self.origin..origin
            } else {
                origin + RUT_CELLS as i64..self.origin + RUT_CELLS as i64
            };
            for cell in leaving {
                let slot = self.slot(cell);
                self.depth[slot] = 0.0;
            }
        }
        self.origin = origin;
    }

    /// The depth of grid node `cell` (0 outside the window), m.
    fn node(&self, cell: i64) -> f64 {
        if self.in_window(cell) {
            self.depth[self.slot(cell)]
        } else {
            0.0
        }
    }

    /// The rut depth at `x_m`, linear between the grid nodes, m.
    pub fn depth_at(&self, x_m: f64) -> f64 {
        let u = x_m / RUT_CELL_M;
        let i = floor_i64(u);
        let f = u - i as f64;
        let (a, b) = (self.node(i), self.node(i + 1));
        a + f * (b - a)
    }

    /// The depth of the rut a wheel with its contact point at `x_m` is in (see the module docs):
    /// the shallower of the depths [`RUT_LOOKAHEAD_M`] ahead and behind, at most `max_m`, and 0
    /// below a nanometre.
    pub(super) fn rut_under(&self, x_m: f64, max_m: f64) -> f64 {
        let d = self
            .depth_at(x_m + RUT_LOOKAHEAD_M)
            .min(self.depth_at(x_m - RUT_LOOKAHEAD_M))
            .min(max_m);
        if d < MIN_RUT_M { 0.0 } else { d }
    }

    /// Records a contact of penetration `z_m` (at most `r_m`) whose contact point went from
    /// `x_m + back_m` to `x_m` in the step, of a wheel of radius `r_m`: every grid node within one
    /// cell of that way takes the rim's depth there (the penetration less the rim's rise over the
    /// node's distance from the way) if it is deeper.
    pub(super) fn mark(&mut self, x_m: f64, back_m: f64, z_m: f64, r_m: f64) {
        if z_m.is_nan() || z_m <= 0.0 || !x_m.is_finite() || !back_m.is_finite() {
            return;
        }
        let z_m = z_m.min(r_m);
        // A contact point moves far less than the window in a step; a runaway step is refused
        // after the fact anyway.
        let back_m = back_m.clamp(-1.0, 1.0);
        let (lo, hi) = (x_m + back_m.min(0.0), x_m + back_m.max(0.0));
        let first = Self::cell(lo - RUT_CELL_M);
        let last = Self::cell(hi + RUT_CELL_M) + 1;
        for cell in first.max(self.origin)..=last.min(self.origin + RUT_CELLS as i64 - 1) {
            let x = cell as f64 * RUT_CELL_M;
            let u = (lo - x).max(x - hi).max(0.0);
            if u > RUT_CELL_M {
                continue;
            }
            let rim = z_m - (r_m - (r_m * r_m - u * u).sqrt());
            let slot = self.slot(cell);
            if rim > self.depth[slot] {
                self.depth[slot] = rim;
            }
        }
    }

    /// Records every soil contact of an evaluation ([`RutMarks`]) for wheels of radius `r_m`,
    /// each wheel's contact points having come `back_m[wheel]` from where they were.
    pub(super) fn record(&mut self, marks: &RutMarks, back_m: &[f64], r_m: f64) {
        for ((contacts, &count), &back) in marks.contacts.iter().zip(&marks.counts).zip(back_m) {
            for &(x, z) in &contacts[..count] {
                self.mark(x, back, z, r_m);
            }
        }
    }

    /// Checks a rut from outside (a saved state): every depth finite, in [0, `max_m`], and the
    /// window where it belongs for a rover with its front axle at `front_x_m`.
    pub(super) fn check(&self, max_m: f64, front_x_m: f64) -> Result<()> {
        if let Some(bad) = self
            .depth
            .iter()
            .find(|d| !(d.is_finite() && (0.0..=max_m).contains(*d)))
        {
            return Err(CoreError::input(
                "state",
                format!("the rover state holds a rut depth of {bad} m (must be in [0, {max_m}])"),
            ));
        }
        // The window follows the front axle of the start of each step: a step's travel behind.
        let expected = Self::origin_for(front_x_m, max_m);
        if (self.origin - expected).abs() > ORIGIN_SLACK_CELLS {
            return Err(CoreError::input(
                "state",
                format!(
                    "the rover state's rut starts at cell {}, but its front axle puts it at \
                     cell {expected} (± {ORIGIN_SLACK_CELLS})",
                    self.origin
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const R: f64 = 0.15;

    #[test]
    fn marks_follow_the_rim_and_interpolate() {
        let mut t = RutTrail::default();
        t.clear(1.0, R);
        t.mark(0.505, 0.0, 0.02, R);
        // Nodes at 0.50 and 0.51 are 5 mm from the contact point: the rim is 83 µm shallower.
        let rim = 0.02 - (R - (R * R - 0.005f64 * 0.005).sqrt());
        assert!((t.depth_at(0.50) - rim).abs() < 1e-15);
        assert!((t.depth_at(0.505) - rim).abs() < 1e-15);
        // Beyond one cell nothing is marked.
        assert_eq!(t.depth_at(0.53), 0.0);
        // A wheel never sees its own marks: 3 cm ahead is virgin.
        assert_eq!(t.rut_under(0.505, R), 0.0);
        // A NaN or a non-positive penetration marks nothing.
        let before = t;
        t.mark(0.6, 0.0, f64::NAN, R);
        t.mark(0.6, 0.0, -0.01, R);
        assert_eq!(t, before);
    }

    #[test]
    fn a_long_step_marks_the_whole_way_and_nothing_ahead() {
        // A contact point that came 7 cm in one step (0.7 m/s at 0.1 s): every node on the way.
        let mut t = RutTrail::default();
        t.clear(1.0, R);
        t.mark(0.50, -0.07, 0.01, R);
        for k in 43..=50 {
            assert!(
                (t.depth_at(k as f64 * 0.01) - 0.01).abs() < 1e-12,
                "node {k}"
            );
        }
        assert_eq!(t.depth_at(0.52), 0.0, "nothing beyond one cell ahead");
        assert_eq!(t.rut_under(0.50, R), 0.0, "so the wheel is on virgin soil");
        // The same way backwards.
        let mut b = RutTrail::default();
        b.clear(1.0, R);
        b.mark(0.43, 0.07, 0.01, R);
        assert_eq!(b.depth_at(0.47), t.depth_at(0.47));
        assert_eq!(b.depth_at(0.41), 0.0);
    }

    #[test]
    fn the_window_moves_both_ways_and_forgets_what_leaves_it() {
        let mut t = RutTrail::default();
        t.clear(1.0, R);
        t.mark(0.9, 0.0, 0.01, R);
        assert!(t.depth_at(0.9) > 0.0);
        t.follow(1.0 + 4.0, R);
        assert!(t.depth_at(0.9) > 0.0, "4 m later the rut is still held");
        t.follow(1.0 + 4.9, R);
        assert_eq!(t.depth_at(0.9), 0.0, "beyond the window it is forgotten");
        // The recycled slots are virgin.
        assert!(t.is_virgin());
        // Moving back forgets what was ahead.
        t.mark(5.8, 0.0, 0.01, R);
        t.follow(5.4, R);
        assert_eq!(t.depth_at(5.8), 0.0);
        assert!(t.is_virgin());
        // A jump beyond the window clears it whole.
        t.mark(5.5, 0.0, 0.01, R);
        t.follow(-20.0, R);
        assert!(t.is_virgin());
        assert_eq!(t.origin, RutTrail::origin_for(-20.0, R));
    }

    #[test]
    fn serialises_in_cell_order_and_back_and_checks_its_origin() {
        let mut t = RutTrail::default();
        t.clear(1.0, R);
        t.follow(3.3, R);
        t.mark(3.0, 0.0, 0.012, R);
        let json = serde_json::to_value(t).unwrap();
        let origin = json["origin"].as_i64().unwrap();
        assert_eq!(origin, RutTrail::origin_for(3.3, R));
        // Cell 300 (x = 3.0 m) is at index 300 − origin of the depths, in cell order.
        assert_eq!(json["depth_m"][(300 - origin) as usize], 0.012);
        let back: RutTrail = serde_json::from_value(json).unwrap();
        assert_eq!(back, t);
        back.check(R, 3.3).unwrap();
        back.check(R, 3.3 + 0.5).unwrap();
        let err = back.check(R, 2.0).unwrap_err().to_string();
        assert!(err.contains("front axle"), "{err}");
        let err = serde_json::from_str::<RutTrail>(r#"{"origin": 0, "depth_m": [0.0]}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("512"), "{err}");
        let far = format!(
            r#"{{"origin": {}, "depth_m": {:?}}}"#,
            i64::MIN,
            vec![0.0; 512]
        );
        let err = serde_json::from_str::<RutTrail>(&far)
            .unwrap_err()
            .to_string();
        assert!(err.contains("beyond"), "{err}");
    }

    #[test]
    fn the_window_holds_the_default_rovers_wheelbase() {
        assert!((max_rut_wheelbase_m(R) - 4.72).abs() < 1e-12);
    }

    #[test]
    fn the_integer_floor_is_floor() {
        for x in [
            -2.5,
            -2.0,
            -1e-12,
            -0.0,
            0.0,
            1e-12,
            0.999,
            1.0,
            7.3,
            -1e8 - 0.5,
            1e8 + 0.5,
        ] {
            assert_eq!(floor_i64(x), x.floor() as i64, "{x}");
        }
    }
}
