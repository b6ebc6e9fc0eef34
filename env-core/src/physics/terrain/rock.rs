//! Rigid obstacles: rock as a second height profile, the *bedrock*, beside the soil's.
//!
//! # Model
//! Every rigid obstacle — a rigid step ([`TerrainFamily::Step`] with `rigid`), a rigid rock of
//! the `rough` family (`rigid_rock_fraction`), a rock outcrop ([`RockPatch`]) — is a piece of
//! rock whose top is a height profile over an x-interval and whose sides go straight down, deep
//! into the ground: a rock is embedded in the soil, not balanced on it. The pieces' upper
//! envelope is one more polyline, the bedrock: their tops where they are, vertical walls at their
//! ends, and elsewhere a floor [`BEDROCK_FLOOR_DEPTH_M`] below the soil's surface (and below the
//! rocks' lowest point), which no wheel reaches. The soil surface is unchanged by a rock: it goes
//! on under it. A soil contact counts only where no rock covers the soil (the rock's top at or
//! above the soil's surface at the contact's point; decided for a contact region by its deepest
//! point, so at a rock's edge the soil's force comes and goes with that point).
//!
//! A wheel meets the soil through the soil profile's contacts and the Wong–Reece model, and the
//! rock through the bedrock's contacts ([`Terrain::rock_contacts`], the same circle–polyline
//! search) and a hard contact with Coulomb friction ([`RockConfig`]). So a wheel sunk in the
//! soil beside a rock meets the rock's buried flank below the soil surface, and the force builds
//! up continuously as it rolls into it; a wheel on a rock's top carries its load on the rock and
//! no longer touches the soil. The ground surface, for placing the rover, sensing and drawing, is
//! the higher of the two ([`Terrain::height`]).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::{MAX_CONTACTS, Terrain, WheelContact, join, validate_interval};
use crate::error::{Result, check_range};
use crate::physics::soil::SoilParams;

// Named only by the docs' links.
#[cfg(doc)]
use super::TerrainFamily;

/// Depth of the bedrock's floor below the lowest point of soil or rock, m: deeper than any wheel
/// centre can go (a wheel's radius is at most 1 m, `rover.wheel.radius_m`), so that no wheel
/// touches it.
pub const BEDROCK_FLOOR_DEPTH_M: f64 = 10.0;

const fn default_rock_friction() -> f64 {
    0.6
}

const fn default_rock_stiffness() -> f64 {
    2.0e5
}

const fn default_rock_friction_velocity() -> f64 {
    1.0e-3
}

/// The wheel–rock contact: a stiff, critically damped normal contact with regularised Coulomb
/// friction (docs/physics.md, “Rigid obstacles”).
///
/// Normal force N = max(k δ − c vₙ, 0) with the penetration δ of the wheel circle into the rock,
/// the normal speed vₙ (positive separating) and c = 2ζ√(k m_eff), ζ the rover's
/// `contact_damping_ratio` and m_eff a third of the side's mass (as for soil). Friction on the
/// rim, along the contact tangent: F = −μ N tanh(v_s / v_f), with the sliding speed of the rim
/// over the rock v_s = v_t − r ω_abs (axle speed along the tangent minus rim speed); it acts on
/// the axle as F t and on the wheel as the torque r F opposing forward spin. The regularisation
/// v_f stands for the rim's elastic creep: below it friction is viscous, so a wheel that should
/// stick creeps at a speed of order v_f.
///
/// JSON example: `{"friction_coefficient": 0.8}`; omitted fields take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct RockConfig {
    /// Coulomb friction coefficient μ between the wheel rim and rock, dimensionless. Default 0.6,
    /// the middle of the 0.5–0.8 commonly assumed for a metal wheel on rock in rocker-bogie
    /// obstacle analyses; the grousers' bite on a rock's edge is in μ (there is no separate
    /// grouser term on rock: a grouser on a hard surface is a point of the rim). Allowed [0, 2].
    #[serde(default = "default_rock_friction")]
    pub friction_coefficient: f64,
    /// Normal contact stiffness k, N/m. Default 2e5: a wheel carrying a third of the default
    /// rover's lunar weight (32 N) penetrates 0.16 mm, and the contact's natural period with a
    /// third of the side's mass (63 ms) spans 13 default physics steps. Allowed [1e3, 1e8].
    #[serde(default = "default_rock_stiffness")]
    #[schemars(extend("x-unit" = "N/m"))]
    pub stiffness_n_m: f64,
    /// Friction regularisation speed v_f, m/s. Default 1e-3, 2% of the 200 m/h command. Allowed
    /// [1e-6, 0.1].
    #[serde(default = "default_rock_friction_velocity")]
    pub friction_velocity_m_s: f64,
}

impl Default for RockConfig {
    fn default() -> Self {
        Self {
            friction_coefficient: default_rock_friction(),
            stiffness_n_m: default_rock_stiffness(),
            friction_velocity_m_s: default_rock_friction_velocity(),
        }
    }
}

impl RockConfig {
    pub(super) fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Checks every field's range, naming the field (prefixed by `path`, e.g. `"terrain.rock"`).
    pub fn validate(&self, path: &str) -> Result<()> {
        check_range(
            &join(path, "friction_coefficient"),
            self.friction_coefficient,
            0.0,
            true,
            2.0,
            true,
        )?;
        check_range(
            &join(path, "stiffness_n_m"),
            self.stiffness_n_m,
            1e3,
            true,
            1e8,
            true,
        )?;
        check_range(
            &join(path, "friction_velocity_m_s"),
            self.friction_velocity_m_s,
            1e-6,
            true,
            0.1,
            true,
        )
    }
}

/// A rock outcrop: bedrock flush with the surface over [x_start, x_end), with vertical sides
/// going down at both ends (so a wheel sunk in the soil before it meets a low ledge as deep as its
/// sinkage).
///
/// JSON example: `{"x_start_m": -5.0, "x_end_m": 5.0}`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RockPatch {
    /// Start of the outcrop, m. Required. Allowed [−1e6, 1e6].
    pub x_start_m: f64,
    /// End of the outcrop, m. Required. Allowed (x_start_m, 1e6].
    pub x_end_m: f64,
}

impl RockPatch {
    /// Checks the interval, naming the field (prefixed by `path`, e.g.
    /// `"terrain.rock_patches[0]"`).
    pub fn validate(&self, path: &str) -> Result<()> {
        validate_interval(path, self.x_start_m, self.x_end_m)
    }
}

/// One rigid obstacle's top: a height profile, x non-decreasing (a vertical face is two vertices
/// at one x), over [first x, last x], or on for ever at the last height if `open_right`.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct RockPiece {
    pub(super) vertices: Vec<[f64; 2]>,
    pub(super) open_right: bool,
}

impl RockPiece {
    fn start(&self) -> f64 {
        self.vertices[0][0]
    }

    fn end(&self) -> f64 {
        if self.open_right {
            f64::INFINITY
        } else {
            self.vertices[self.vertices.len() - 1][0]
        }
    }

    /// The top's height at `x` approached from the left (`right` false) or from the right: on a
    /// vertical face the lower or the upper end, as a height field sees it going towards +x.
    fn top(&self, x: f64, right: bool) -> f64 {
        let v = &self.vertices;
        let last = v[v.len() - 1];
        // Past the last vertex (or on it, approached from the right, where a closed piece has
        // ended): the last height. On it from the left, the search below finds the lower end of
        // a vertical face there.
        if x > last[0] || (x == last[0] && (right || self.open_right)) {
            return last[1];
        }
        // The first vertex at or right of x (from the left) or strictly right of it.
        let k = if right {
            v.partition_point(|p| p[0] <= x)
        } else {
            v.partition_point(|p| p[0] < x)
        };
        if k == 0 {
            return v[0][1];
        }
        let (a, b) = (v[k - 1], v[k]);
        if b[0] == x {
            b[1]
        } else if a[0] == x {
            a[1]
        } else {
            a[1] + (b[1] - a[1]) * (x - a[0]) / (b[0] - a[0])
        }
    }
}

/// The bedrock polyline of `pieces` over a floor at height `floor_m(x)`: their upper envelope,
/// evaluated at every vertex of every piece (exact where the pieces do not cross between
/// vertices), vertical walls where a piece starts or ends, the floor elsewhere (straight between
/// the pieces' ends). Returns `None` without pieces.
pub(super) fn bedrock_polyline(
    pieces: &[RockPiece],
    floor_m: impl Fn(f64) -> f64,
) -> Option<Vec<[f64; 2]>> {
    if pieces.is_empty() {
        return None;
    }
    let mut xs: Vec<f64> = pieces
        .iter()
        .flat_map(|p| p.vertices.iter().map(|v| v[0]))
        .collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let mut order: Vec<usize> = (0..pieces.len()).collect();
    order.sort_by(|&a, &b| pieces[a].start().total_cmp(&pieces[b].start()));
    let first_x = xs[0];
    let mut out = vec![[first_x - 1.0, floor_m(first_x - 1.0)]];
    let mut next = 0;
    let mut active: Vec<usize> = Vec::new();
    for &x in &xs {
        while next < order.len() && pieces[order[next]].start() <= x {
            active.push(order[next]);
            next += 1;
        }
        // From the left: pieces with start < x ≤ end; from the right: start ≤ x < end.
        let floor = floor_m(x);
        let mut left = floor;
        let mut right = floor;
        for &i in &active {
            let p = &pieces[i];
            if p.start() < x && x <= p.end() {
                left = left.max(p.top(x, false));
            }
            if p.start() <= x && x < p.end() {
                right = right.max(p.top(x, true));
            }
        }
        out.push([x, left]);
        if right != left {
            out.push([x, right]);
        }
        active.retain(|&i| pieces[i].end() > x);
    }
    let last = out[out.len() - 1];
    if last[1] == floor_m(last[0]) {
        out.push([last[0] + 1.0, floor_m(last[0] + 1.0)]);
    }
    out.dedup();
    Some(out)
}

/// The bedrock terrain of `pieces` (see [`bedrock_polyline`]) under the soil profile `soil`: its
/// floor follows the soil's surface [`BEDROCK_FLOOR_DEPTH_M`] below it (and below the pieces'
/// lowest point), and continues as the soil does beyond its ends (a downhill slope's soil never
/// falls below it), except after a piece that goes on for ever (a rigid step's level top).
pub(super) fn build_bedrock(pieces: &[RockPiece], soil: &Terrain) -> Result<Option<Terrain>> {
    let rock_min = pieces
        .iter()
        .flat_map(|p| p.vertices.iter().map(|v| v[1]))
        .fold(f64::INFINITY, f64::min);
    let floor = |x: f64| soil.profile_height(x).min(rock_min) - BEDROCK_FLOOR_DEPTH_M;
    let Some(vertices) = bedrock_polyline(pieces, floor) else {
        return Ok(None);
    };
    let open = pieces.iter().any(|p| p.open_right);
    let right_slope = if open { 0.0 } else { soil.right_slope };
    Terrain::from_polyline(
        vertices,
        soil.left_slope,
        right_slope,
        vec![SoilParams::default()],
        Vec::new(),
    )
    .map(Some)
}

impl Terrain {
    /// A rock outcrop over [a, b): the soil profile's own shape there (its vertices inside, its
    /// heights at both ends), as a piece of rock.
    pub(super) fn outcrop(&self, a: f64, b: f64) -> RockPiece {
        let mut vertices = vec![[a, self.profile_height(a)]];
        let start = self.vertices.partition_point(|v| v[0] <= a);
        vertices.extend(self.vertices[start..].iter().take_while(|v| v[0] < b));
        // The height at b approached from the left (the soil profile is continuous except at a
        // vertical wall exactly at b, where the left end is the one under the outcrop).
        let at_b = self
            .vertices
            .iter()
            .find(|v| v[0] == b)
            .map_or_else(|| self.profile_height(b), |v| v[1]);
        vertices.push([b, at_b]);
        RockPiece {
            vertices,
            open_right: false,
        }
    }

    /// The bedrock profile of the terrain's rigid obstacles, if it has any (see the module docs
    /// of [`crate::physics::terrain`], “Rigid obstacles”).
    pub fn bedrock(&self) -> Option<&Terrain> {
        self.bedrock.as_deref()
    }

    /// The wheel–rock contact's material.
    pub fn rock(&self) -> &RockConfig {
        &self.rock
    }

    /// Contacts of a wheel circle with the rigid obstacles, as [`Terrain::wheel_contacts`] does
    /// for the soil (penetration, normal, tangent, point; `soil_index` is the soil under the
    /// point). Returns 0 on a terrain without rigid obstacles. Allocates nothing.
    pub fn rock_contacts(
        &self,
        center_x_m: f64,
        center_z_m: f64,
        radius_m: f64,
        out: &mut [WheelContact; MAX_CONTACTS],
    ) -> usize {
        let Some(bedrock) = self.bedrock.as_deref() else {
            *out = [WheelContact::default(); MAX_CONTACTS];
            return 0;
        };
        let count = bedrock.wheel_contacts(center_x_m, center_z_m, radius_m, out);
        for c in &mut out[..count] {
            c.soil_index = self.soil_index(c.point_w[0]);
        }
        count
    }
}
