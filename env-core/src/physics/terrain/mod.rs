//! Terrain: 2-D height profiles with soil patches, and wheel–terrain contact.
//!
//! # Frames and units
//! World frame, side view: x forward along the traverse, z up, both in metres. Angles are radians
//! except config fields named `*_deg`. A terrain is a height profile z = h(x) plus a soil that may
//! change along x ([`SoilPatch`]).
//!
//! # Families ([`TerrainFamily`])
//! - `flat`: h = 0.
//! - `slope`: flat up to `run_in_m`, then a constant incline of `angle_deg` (negative = downhill)
//!   that goes on for ever.
//! - `ditch`: a trapezoidal trench whose near top edge is at `start_m`, `depth_m` deep and
//!   `top_width_m` wide at the surface, with both walls at `wall_angle_deg` from the horizontal
//!   (90° = vertical walls). The bottom width is `top_width − 2 depth / tan(wall_angle)`.
//! - `rough`: seeded procedural roughness plus rocks, see [`TerrainFamily::Rough`].
//! - `profile`: user (x, h) points joined by straight lines.
//!
//! Beyond the described region every profile continues straight: horizontally, except the incline
//! of `slope`, which never ends.
//!
//! # Representation
//! [`TerrainConfig::build`] turns every family into one polyline whose x never decreases (a vertical
//! wall is two vertices at the same x), with exact vertices for `flat`, `slope`, `ditch` and
//! `profile` — so a ditch corner is a sharp vertex — and uniform samples every `resolution_m` for
//! `rough`. A uniform grid over x maps any x to the first segment that can lie under it, so finding
//! the segments under a wheel costs O(1) plus the number of segments in its footprint.
//! [`Terrain::height`] and [`Terrain::slope_angle`] interpolate the polyline; at a vertex (and on
//! a vertical wall) they take the segment to the right, so h is right-continuous.
//!
//! # Contact ([`Terrain::wheel_contacts`])
//! The wheel is a circle of radius r about its centre c; the ground is everything below the
//! polyline. For each segment whose x-range overlaps [cx − r, cx + r] (plus the straight
//! extensions when the footprint reaches past the ends) the point of the segment closest to c is
//! computed. The distance from c to the profile, followed along the profile, has local minima at
//! perpendicular feet inside a segment and at convex vertices (where both neighbouring segments
//! are closest at their shared vertex; the normal there is along c − vertex). A minimum counts only
//! if c is on the air side of the segment(s) it belongs to. Each minimum closer than r is a contact
//! candidate with penetration r − distance, which is the Wong–Reece sinkage z.
//!
//! A sampled or concave profile produces several neighbouring minima for what is physically one
//! contact region, so the contacts are picked as follows: the deepest candidate is the first
//! contact; the second is the deepest remaining candidate that lies more than
//! [`SECOND_CONTACT_MIN_SEPARATION`] × r from the first along the profile *and* whose normal
//! differs from the first's by more than [`SECOND_CONTACT_MIN_ANGLE_DEG`]. So a wheel against a
//! ditch wall touches the bottom and the wall (two contacts), while a wheel astride the gentle
//! concave kink at the foot of an 8° slope gets one contact, the deeper one. At most
//! [`MAX_CONTACTS`] contacts are returned, deepest first.
//!
//! If the centre is inside the ground (below h(cx)) the wheel has sunk by more than its radius,
//! which the dynamics should never allow; one contact is then returned at the closest surface
//! point with penetration exactly r (the edge of the Wong–Reece model's domain, z ≤ r) and the
//! outward normal of the surface there, so the contact pushes the wheel out the shortest way.

use crate::error::{CoreError, Result};
use crate::physics::soil::SoilParams;

mod config;
mod contact;
mod grid;
mod profile;
mod rock;
#[cfg(test)]
mod tests;

pub use config::{SoilPatch, TerrainConfig, TerrainFamily};
use grid::Segment;
pub use rock::{BEDROCK_FLOOR_DEPTH_M, RockConfig, RockPatch};

/// Most contacts one wheel can have with the profile (e.g. a ditch bottom and a wall at once).
pub const MAX_CONTACTS: usize = 2;
/// Default sampling resolution of rough terrain, m.
pub const DEFAULT_RESOLUTION_M: f64 = 0.005;
/// Minimum separation along the profile between two contacts of one wheel, as a fraction of the
/// wheel radius.
///
/// It only guards against counting one smooth region twice; the normal-angle rule does most of
/// the work. A wheel in the corner of a trench whose walls rise at α from its bottom touches them
/// at about 2 (r − z) tan(α/2) apart, so 0.25 r keeps both contacts for every α above the
/// [`SECOND_CONTACT_MIN_ANGLE_DEG`] threshold (0.5 r would drop the wall of a 25° ditch).
pub const SECOND_CONTACT_MIN_SEPARATION: f64 = 0.25;
/// Minimum angle between the normals of two contacts of one wheel, degrees: neighbouring minima
/// of a sampled smooth profile, or the two sides of a gentle concave kink, have normals closer
/// than this and count as one contact.
pub const SECOND_CONTACT_MIN_ANGLE_DEG: f64 = 20.0;
/// Number of sinusoids summed by the `rough` family.
pub const ROUGH_COMPONENTS: usize = 24;
/// Largest number of samples a `rough` terrain may have ((length − flat start) / resolution),
/// and of points a `profile` may have: 2²⁰, e.g. 5.2 km at the default 5 mm resolution or 105 m
/// at the finest, 0.1 mm. A built terrain holds about [`BYTES_PER_VERTEX`] bytes per vertex, so
/// one terrain takes at most about 75 MB ([`TerrainConfig::estimated_bytes`]); a vector env whose
/// sub-envs build their own terrains holds one per sub-env.
pub const MAX_ROUGH_SAMPLES: f64 = 1_048_576.0;
/// Memory of one built terrain vertex, bytes: the vertex itself, its segment and its grid cell
/// (and, while a `rough` terrain is sampled, less than that again in scratch buffers).
pub const BYTES_PER_VERTEX: usize =
    std::mem::size_of::<[f64; 2]>() + std::mem::size_of::<Segment>() + std::mem::size_of::<usize>();
/// Largest expected number of rocks a `rough` terrain may have (rocks_per_m × length).
pub const MAX_ROUGH_ROCKS: f64 = 1.0e6;
/// Bound on every coordinate in a terrain config, m: |x|, |h| ≤ this.
pub const COORDINATE_LIMIT_M: f64 = 1.0e6;

/// One contact region between a wheel circle and the profile.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WheelContact {
    /// r − distance(centre, profile), m; > 0 in contact. This is the Wong–Reece sinkage z.
    pub penetration_m: f64,
    /// Unit contact normal (world x, z), from the ground towards the wheel centre.
    pub normal_w: [f64; 2],
    /// Unit contact tangent (world x, z): the normal rotated by −90°, so (+1, 0) on flat ground
    /// (the direction of forward travel).
    pub tangent_w: [f64; 2],
    /// The point of the profile closest to the wheel centre (world x, z), m.
    pub point_w: [f64; 2],
    /// Index into [`Terrain::soils`] of the soil under `point_w`.
    pub soil_index: usize,
}

/// An immutable, precomputed terrain: a polyline with straight extensions, a grid index over it,
/// and the resolved soils. `Send + Sync`; share it between environments behind an `Arc`.
#[derive(Debug, Clone)]
pub struct Terrain {
    /// Polyline vertices (x, z), m; x non-decreasing, no two consecutive vertices equal.
    vertices: Vec<[f64; 2]>,
    /// The polyline's segments, vertex k to vertex k + 1, with their precomputed geometry.
    segments: Vec<Segment>,
    /// dh/dx of the straight extension left of the first vertex.
    left_slope: f64,
    /// dh/dx of the straight extension right of the last vertex.
    right_slope: f64,
    /// Unit direction (towards +x) of the left extension.
    left_dir: [f64; 2],
    /// Unit direction (towards +x) of the right extension.
    right_dir: [f64; 2],
    /// Width of one grid cell, m; the grid starts at the first vertex's x.
    cell_m: f64,
    /// For each grid cell, a lower bound on the index of the first segment that ends right of
    /// any x in the cell (see [`Terrain::first_segment_ending_after`]).
    cell_first_segment: Vec<usize>,
    /// Resolved soils: index 0 the base soil, then one per patch.
    soils: Vec<SoilParams>,
    /// [x_start, x_end) of each patch; patch i has soil i + 1.
    patches: Vec<(f64, f64)>,
    /// The rigid obstacles' profile (see the `rock` module), if the terrain has any.
    bedrock: Option<Box<Terrain>>,
    /// The wheel–rock contact's material.
    rock: RockConfig,
}

/// `path.name` (`"terrain"` + `"soil"` → `"terrain.soil"`).
pub(super) fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

/// Checks an interval [x_start, x_end) of a patch or an outcrop at `path`: both ends within
/// ±[`COORDINATE_LIMIT_M`] and x_end > x_start, naming the field.
pub(super) fn validate_interval(path: &str, x_start_m: f64, x_end_m: f64) -> Result<()> {
    let lim = COORDINATE_LIMIT_M;
    crate::error::check_range(&join(path, "x_start_m"), x_start_m, -lim, true, lim, true)?;
    crate::error::check_range(&join(path, "x_end_m"), x_end_m, x_start_m, false, lim, true)
}

/// An empty vector with room for exactly `len` elements, or a config error naming the terrain
/// profile when the memory is not there (issue 14: allocations sized from user input are checked,
/// never an abort).
fn try_vec<T>(len: usize, what: &str) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len).map_err(|_| {
        CoreError::config(
            "terrain.profile",
            format!(
                "cannot allocate {} bytes for the terrain's {what} ({len} elements): shorten the \
                 profile or coarsen terrain.resolution_m",
                len.saturating_mul(std::mem::size_of::<T>())
            ),
        )
    })?;
    Ok(v)
}
