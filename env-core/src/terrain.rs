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

use std::f64::consts::{PI, TAU};

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result, check_range};
use crate::soil::{SoilParams, SoilSpec};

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

const fn default_slope_run_in_m() -> f64 {
    1.0
}
const fn default_slope_angle_deg() -> f64 {
    8.0
}
const fn default_ditch_start_m() -> f64 {
    1.5
}
const fn default_ditch_depth_m() -> f64 {
    0.1
}
const fn default_ditch_top_width_m() -> f64 {
    0.5
}
const fn default_ditch_wall_angle_deg() -> f64 {
    45.0
}
const fn default_step_start_m() -> f64 {
    1.5
}
const fn default_step_height_m() -> f64 {
    0.05
}
const fn default_step_face_angle_deg() -> f64 {
    45.0
}
const fn default_rough_amplitude_m() -> f64 {
    0.02
}
const fn default_rough_wavelength_m() -> f64 {
    0.5
}
const fn default_rough_rocks_per_m() -> f64 {
    0.2
}
const fn default_rough_rock_height_m() -> f64 {
    0.04
}
const fn default_rough_flat_start_m() -> f64 {
    1.0
}
const fn default_rough_length_m() -> f64 {
    30.0
}

/// The shape of a terrain, as written in a config (`"family"` names the variant).
///
/// JSON example: `{"family": "ditch", "depth_m": 0.08}`; omitted fields take their defaults and
/// unknown fields are rejected (also for `flat`, which has none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "family", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TerrainFamily {
    /// Level ground, h(x) = 0. The default.
    // An empty struct variant rather than a unit one: serde ignores extra fields beside the tag of
    // a unit variant even with `deny_unknown_fields`, so `{"family": "flat", "angle_deg": 8}` (a
    // slope with the wrong family) would pass silently.
    Flat {},
    /// Flat until `run_in_m`, then a constant incline: h(x) = (x − run_in) tan(angle) for
    /// x ≥ run_in.
    Slope {
        /// x where the incline starts, m. Default 1.0. Allowed [−1e6, 1e6].
        #[serde(default = "default_slope_run_in_m")]
        run_in_m: f64,
        /// Incline angle, degrees; negative is downhill. Default 8 (about 35% slip for the
        /// paper's soil and wheel). Allowed [−60, 60].
        #[serde(default = "default_slope_angle_deg")]
        angle_deg: f64,
    },
    /// A trapezoidal trench: the surface drops at `start_m` and comes back at
    /// `start_m + top_width_m`.
    Ditch {
        /// x of the near top edge, m. Default 1.5. Allowed [−1e6, 1e6].
        #[serde(default = "default_ditch_start_m")]
        start_m: f64,
        /// Depth below the surrounding surface, m. Default 0.1. Allowed (0, 100].
        #[serde(default = "default_ditch_depth_m")]
        depth_m: f64,
        /// Width at the surface, m. Default 0.5. Allowed (0, 1000], and at least
        /// 2 depth / tan(wall angle) so that the bottom width is not negative.
        #[serde(default = "default_ditch_top_width_m")]
        top_width_m: f64,
        /// Angle of both walls from the horizontal, degrees; 90 is vertical. Default 45.
        /// Allowed (0, 90]. With the defaults the bottom is 0.3 m wide, one wheel diameter.
        #[serde(default = "default_ditch_wall_angle_deg")]
        wall_angle_deg: f64,
    },
    /// A single step (a ledge): level ground up to `start_m`, a face rising `height_m` (falling,
    /// for a negative height) at `face_angle_deg`, then level ground at the new height.
    Step {
        /// x of the foot of the face, m. Default 1.5. Allowed [−1e6, 1e6].
        #[serde(default = "default_step_start_m")]
        start_m: f64,
        /// Height of the step, m; negative steps down. Default 0.05 (a third of the default
        /// wheel's radius). Allowed [−1, 1].
        #[serde(default = "default_step_height_m")]
        height_m: f64,
        /// Angle of the face from the horizontal, degrees; 90 is a vertical face. Default 45.
        /// Allowed (0, 90].
        #[serde(default = "default_step_face_angle_deg")]
        face_angle_deg: f64,
    },
    /// Seeded procedural roughness plus rocks, flat outside [`flat_start_m`, `length_m`].
    ///
    /// Roughness: a sum of 24 ([`ROUGH_COMPONENTS`]) sinusoids A_i sin(2π x/λ_i + φ_i). The wavelengths
    /// are log-stratified over [λ/4, 4λ] (one random λ_i in each of the equal log-width strata),
    /// the phases φ_i uniform in [0, 2π), and A_i ∝ λ_i × U(0.5, 1): amplitude proportional to
    /// wavelength gives each component the same slope, the power spectral density ∝ Ω⁻² that is
    /// the classic model of natural terrain (Wong, *Theory of Ground Vehicles*, §7.1). The A_i
    /// are scaled so that the RMS height √(Σ A_i²/2) equals `amplitude_m` exactly. The roughness
    /// fades in over one wavelength λ after `flat_start_m` and out over the last λ before
    /// `length_m` (raised-cosine ramps), so the profile is continuous.
    ///
    /// Rocks: a Poisson process of rate `rocks_per_m` places rock centres; each rock is a
    /// half-cosine bump H (1 + cos(π s / (2H)))/2 for |s| ≤ 2H — base width 4H, steepest flank
    /// atan(π/4) ≈ 38° — with H uniform in [rock_height/4, rock_height]. Rocks lie wholly inside
    /// [flat_start, length]; overlapping rocks take the higher of the two; rocks sit on top of
    /// the roughness.
    ///
    /// The profile is sampled at x = i × resolution (`resolution_m`) inside the rough region, with
    /// exact vertices at `flat_start_m` and `length_m`; the random draws come from a ChaCha8
    /// generator seeded with the build seed, so one seed gives one terrain.
    Rough {
        /// RMS height of the roughness, m. Default 0.02. Allowed [0, 10].
        #[serde(default = "default_rough_amplitude_m")]
        amplitude_m: f64,
        /// Nominal wavelength λ, m; components span [λ/4, 4λ]. Default 0.5. Allowed (0, 1000],
        /// and at least 16 × `resolution_m` so that the shortest component has 4 samples.
        #[serde(default = "default_rough_wavelength_m")]
        wavelength_m: f64,
        /// Mean number of rocks per metre, 1/m. Default 0.2. Allowed [0, 1000], with at most 10⁶
        /// rocks expected over the length ([`MAX_ROUGH_ROCKS`]).
        #[serde(default = "default_rough_rocks_per_m")]
        rocks_per_m: f64,
        /// Height of the tallest rock, m. Default 0.04. Allowed [0, 10].
        #[serde(default = "default_rough_rock_height_m")]
        rock_height_m: f64,
        /// Length of level ground at the start (x from −∞ to this), m, so the rover starts on
        /// level ground. Default 1.0. Allowed [0, `length_m`).
        #[serde(default = "default_rough_flat_start_m")]
        flat_start_m: f64,
        /// End of the rough region, m; flat beyond. Default 30. Allowed (0, 1e6], with at most 2²⁰
        /// samples ([`MAX_ROUGH_SAMPLES`]).
        #[serde(default = "default_rough_length_m")]
        length_m: f64,
    },
    /// User points joined by straight lines, flat beyond the first and last point.
    Profile {
        /// (x, h) points, m; x strictly increasing, every coordinate finite. Default none, which is
        /// an error: a `profile` needs its points. Allowed: 2 to 2²⁰ points
        /// ([`MAX_ROUGH_SAMPLES`]), each coordinate of magnitude ≤ 1e6 m ([`COORDINATE_LIMIT_M`]).
        #[serde(default)]
        points: Vec<[f64; 2]>,
    },
}

impl Default for TerrainFamily {
    fn default() -> Self {
        Self::Flat {}
    }
}

/// Joins a config path and a field name (`"terrain"` + `"soil"` → `"terrain.soil"`).
fn join(path: &str, name: &str) -> String {
    if path.is_empty() {
        name.to_string()
    } else {
        format!("{path}.{name}")
    }
}

impl TerrainFamily {
    /// The family's config name (`flat`, `slope`, `ditch`, `rough`, `profile`).
    pub fn name(&self) -> &'static str {
        match self {
            Self::Flat {} => "flat",
            Self::Slope { .. } => "slope",
            Self::Ditch { .. } => "ditch",
            Self::Step { .. } => "step",
            Self::Rough { .. } => "rough",
            Self::Profile { .. } => "profile",
        }
    }

    /// Checks every field's range, naming the field (prefixed by `path`, e.g.
    /// `"terrain.profile"`). `resolution_m` is the terrain's sampling resolution, which bounds the
    /// `rough` family's wavelength and length.
    pub fn validate(&self, path: &str, resolution_m: f64) -> Result<()> {
        let f = |name: &str| join(path, name);
        let lim = COORDINATE_LIMIT_M;
        match *self {
            Self::Flat {} => Ok(()),
            Self::Slope {
                run_in_m,
                angle_deg,
            } => {
                check_range(&f("run_in_m"), run_in_m, -lim, true, lim, true)?;
                check_range(&f("angle_deg"), angle_deg, -60.0, true, 60.0, true)
            }
            Self::Ditch {
                start_m,
                depth_m,
                top_width_m,
                wall_angle_deg,
            } => {
                check_range(&f("start_m"), start_m, -lim, true, lim, true)?;
                check_range(&f("depth_m"), depth_m, 0.0, false, 100.0, true)?;
                check_range(&f("top_width_m"), top_width_m, 0.0, false, 1000.0, true)?;
                check_range(&f("wall_angle_deg"), wall_angle_deg, 0.0, false, 90.0, true)?;
                let wall_run = ditch_wall_run_m(depth_m, wall_angle_deg);
                let bottom_m = top_width_m - 2.0 * wall_run;
                // A tolerance of a few ulps of the top width, so that a V-ditch written with the
                // exact top width is not rejected for rounding.
                if bottom_m < -1e-12 * top_width_m {
                    return Err(CoreError::config(
                        f("top_width_m"),
                        format!(
                            "{top_width_m} is too narrow: the bottom width top_width_m − 2 depth_m \
                             / tan(wall_angle_deg) = {bottom_m} m must be ≥ 0; with depth_m = \
                             {depth_m} and wall_angle_deg = {wall_angle_deg} the top must be at \
                             least {} m wide (or reduce depth_m, or steepen the walls)",
                            2.0 * wall_run
                        ),
                    ));
                }
                Ok(())
            }
            Self::Step {
                start_m,
                height_m,
                face_angle_deg,
            } => {
                check_range(&f("start_m"), start_m, -lim, true, lim, true)?;
                check_range(&f("height_m"), height_m, -1.0, true, 1.0, true)?;
                check_range(&f("face_angle_deg"), face_angle_deg, 0.0, false, 90.0, true)
            }
            Self::Rough {
                amplitude_m,
                wavelength_m,
                rocks_per_m,
                rock_height_m,
                flat_start_m,
                length_m,
            } => {
                check_range(&f("amplitude_m"), amplitude_m, 0.0, true, 10.0, true)?;
                check_range(&f("wavelength_m"), wavelength_m, 0.0, false, 1000.0, true)?;
                if wavelength_m < 16.0 * resolution_m {
                    return Err(CoreError::config(
                        f("wavelength_m"),
                        format!(
                            "{wavelength_m} is too short for the sampling resolution \
                             {resolution_m} m: allowed ≥ 16 × resolution_m = {} m, so that the \
                             shortest component (wavelength/4) has at least 4 samples",
                            16.0 * resolution_m
                        ),
                    ));
                }
                check_range(&f("length_m"), length_m, 0.0, false, lim, true)?;
                check_range(&f("flat_start_m"), flat_start_m, 0.0, true, length_m, false)?;
                let samples = (length_m - flat_start_m) / resolution_m;
                if samples > MAX_ROUGH_SAMPLES {
                    return Err(CoreError::config(
                        f("length_m"),
                        format!(
                            "{length_m} needs {samples:.0} samples at resolution {resolution_m} \
                             m: allowed at most {MAX_ROUGH_SAMPLES:.0} ((length_m − flat_start_m) \
                             / resolution_m)"
                        ),
                    ));
                }
                check_range(&f("rocks_per_m"), rocks_per_m, 0.0, true, 1000.0, true)?;
                if rocks_per_m * length_m > MAX_ROUGH_ROCKS {
                    return Err(CoreError::config(
                        f("rocks_per_m"),
                        format!(
                            "{rocks_per_m} gives {:.0} rocks over length_m = {length_m}: allowed \
                             at most {MAX_ROUGH_ROCKS:.0}",
                            rocks_per_m * length_m
                        ),
                    ));
                }
                check_range(&f("rock_height_m"), rock_height_m, 0.0, true, 10.0, true)
            }
            Self::Profile { ref points } => {
                if points.len() as f64 > MAX_ROUGH_SAMPLES {
                    return Err(CoreError::config(
                        f("points"),
                        format!(
                            "{} points given: allowed at most {MAX_ROUGH_SAMPLES:.0}",
                            points.len()
                        ),
                    ));
                }
                if points.len() < 2 {
                    return Err(CoreError::config(
                        f("points"),
                        format!(
                            "{} point(s) given: a profile needs at least 2 (x, h) points",
                            points.len()
                        ),
                    ));
                }
                for (i, p) in points.iter().enumerate() {
                    let field = f(&format!("points[{i}]"));
                    for value in p {
                        if !(value.is_finite() && value.abs() <= lim) {
                            return Err(CoreError::config(
                                field,
                                format!(
                                    "[{}, {}] is out of range: both coordinates must be finite \
                                     and inside [−{lim}, {lim}] m",
                                    p[0], p[1]
                                ),
                            ));
                        }
                    }
                    if i > 0 && p[0] <= points[i - 1][0] {
                        return Err(CoreError::config(
                            field,
                            format!(
                                "x = {} does not increase: x must be strictly increasing, and \
                                 the previous point has x = {}",
                                p[0],
                                points[i - 1][0]
                            ),
                        ));
                    }
                }
                Ok(())
            }
        }
    }

    /// Number of polyline vertices the family builds at `resolution_m` (before removing
    /// duplicates; an upper bound for `rough`). Assumes `validate` passed.
    pub fn vertex_count(&self, resolution_m: f64) -> usize {
        match *self {
            Self::Flat {} | Self::Slope { .. } | Self::Step { .. } => 2,
            Self::Ditch { .. } => 4,
            Self::Rough {
                flat_start_m,
                length_m,
                ..
            } => rough_grid(flat_start_m, length_m, resolution_m).2,
            Self::Profile { ref points } => points.len(),
        }
    }

    /// The polyline and the slopes dh/dx of its left and right extensions. Assumes `validate`
    /// passed. Allocations sized by the config are checked (a config error, not an abort).
    fn polyline(&self, resolution_m: f64, seed: u64) -> Result<(Vec<[f64; 2]>, f64, f64)> {
        Ok(match *self {
            Self::Flat {} => (vec![[0.0, 0.0], [1.0, 0.0]], 0.0, 0.0),
            Self::Slope {
                run_in_m,
                angle_deg,
            } => (
                vec![[run_in_m - 1.0, 0.0], [run_in_m, 0.0]],
                0.0,
                angle_deg.to_radians().tan(),
            ),
            Self::Ditch {
                start_m,
                depth_m,
                top_width_m,
                wall_angle_deg,
            } => {
                let run = ditch_wall_run_m(depth_m, wall_angle_deg);
                let end_m = start_m + top_width_m;
                let middle_m = start_m + 0.5 * top_width_m;
                let mut v = vec![
                    [start_m, 0.0],
                    [(start_m + run).min(middle_m), -depth_m],
                    [(end_m - run).max(middle_m), -depth_m],
                    [end_m, 0.0],
                ];
                v.dedup(); // a V-ditch has one bottom vertex
                (v, 0.0, 0.0)
            }
            Self::Step {
                start_m,
                height_m,
                face_angle_deg,
            } => {
                if height_m == 0.0 {
                    return Ok((vec![[start_m, 0.0], [start_m + 1.0, 0.0]], 0.0, 0.0));
                }
                let run = ditch_wall_run_m(height_m.abs(), face_angle_deg);
                (vec![[start_m, 0.0], [start_m + run, height_m]], 0.0, 0.0)
            }
            Self::Rough {
                amplitude_m,
                wavelength_m,
                rocks_per_m,
                rock_height_m,
                flat_start_m,
                length_m,
            } => {
                let rough = RoughSpec {
                    amplitude_m,
                    wavelength_m,
                    rocks_per_m,
                    rock_height_m,
                    flat_start_m,
                    length_m,
                };
                (rough.sample(resolution_m, seed)?, 0.0, 0.0)
            }
            Self::Profile { ref points } => {
                let mut v = try_vec(points.len(), "profile points")?;
                v.extend_from_slice(points);
                (v, 0.0, 0.0)
            }
        })
    }
}

/// Horizontal run of a ditch wall or a step's face, m: depth / tan(angle), exactly 0 for a
/// vertical wall (where tan(90°) in floating point would leave a 1e-17 m sliver).
fn ditch_wall_run_m(depth_m: f64, wall_angle_deg: f64) -> f64 {
    if wall_angle_deg >= 90.0 {
        0.0
    } else {
        depth_m / wall_angle_deg.to_radians().tan()
    }
}

/// The first and last grid index strictly inside (flat_start, length) and the number of
/// vertices sampled (those, plus the exact vertices at both ends, plus one of slack).
fn rough_grid(flat_start_m: f64, length_m: f64, resolution_m: f64) -> (i64, i64, usize) {
    let first = (flat_start_m / resolution_m).floor() as i64 + 1;
    let last = (length_m / resolution_m).ceil() as i64 - 1;
    (first, last, (last - first).max(0) as usize + 3)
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

/// The `rough` family's parameters, gathered for the sampler.
struct RoughSpec {
    amplitude_m: f64,
    wavelength_m: f64,
    rocks_per_m: f64,
    rock_height_m: f64,
    flat_start_m: f64,
    length_m: f64,
}

impl RoughSpec {
    /// Samples the profile at x = i × resolution over [flat_start, length] (see
    /// [`TerrainFamily::Rough`] for the model).
    fn sample(&self, resolution_m: f64, seed: u64) -> Result<Vec<[f64; 2]>> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);

        // (wavenumber 2π/λ_i, amplitude A_i, phase φ_i) of each sinusoid.
        let mut components = [(0.0_f64, 0.0_f64, 0.0_f64); ROUGH_COMPONENTS];
        let shortest_m = self.wavelength_m / 4.0;
        let mut sum_sq = 0.0;
        for (i, c) in components.iter_mut().enumerate() {
            let stratum: f64 = rng.random();
            let lambda = shortest_m * 16.0_f64.powf((i as f64 + stratum) / ROUGH_COMPONENTS as f64);
            let weight = lambda * rng.random_range(0.5..1.0);
            let phase = rng.random_range(0.0..TAU);
            sum_sq += weight * weight;
            *c = (TAU / lambda, weight, phase);
        }
        let scale = if sum_sq > 0.0 {
            self.amplitude_m * (2.0 / sum_sq).sqrt()
        } else {
            0.0
        };

        // Grid points i × resolution strictly inside (flat_start, length), plus exact vertices at
        // both ends, so that the profile is exactly flat outside [flat_start, length].
        let (first, last, count) = rough_grid(self.flat_start_m, self.length_m, resolution_m);
        let mut xs = try_vec(count, "rough samples")?;
        xs.push(self.flat_start_m);
        xs.extend(
            (first..=last)
                .map(|i| i as f64 * resolution_m)
                .filter(|&x| x > self.flat_start_m && x < self.length_m),
        );
        xs.push(self.length_m);

        let ramp = |from_edge_m: f64| {
            if from_edge_m <= 0.0 {
                0.0
            } else if from_edge_m >= self.wavelength_m {
                1.0
            } else {
                0.5 * (1.0 - (PI * from_edge_m / self.wavelength_m).cos())
            }
        };
        let mut heights: Vec<f64> = try_vec(xs.len(), "rough heights")?;
        heights.extend(xs.iter().map(|&x| {
            let weight = ramp(x - self.flat_start_m) * ramp(self.length_m - x);
            if weight > 0.0 {
                let sum: f64 = components
                    .iter()
                    .map(|&(k, a, phase)| a * (k * x + phase).sin())
                    .sum();
                weight * scale * sum
            } else {
                0.0
            }
        }));

        if self.rocks_per_m > 0.0 && self.rock_height_m > 0.0 {
            let mut rocks: Vec<f64> = try_vec(xs.len(), "rock heights")?;
            rocks.resize(xs.len(), 0.0);
            let mut centre_m = self.flat_start_m;
            loop {
                // Exponential gaps make a Poisson process; 1 − U is in (0, 1], so ln is finite.
                let u: f64 = rng.random();
                centre_m += -(1.0 - u).ln() / self.rocks_per_m;
                if centre_m >= self.length_m {
                    break;
                }
                let height_m = self.rock_height_m * rng.random_range(0.25..=1.0);
                let half_width_m = 2.0 * height_m;
                if centre_m - half_width_m < self.flat_start_m
                    || centre_m + half_width_m > self.length_m
                {
                    continue;
                }
                let lo = xs.partition_point(|&x| x < centre_m - half_width_m);
                let hi = xs.partition_point(|&x| x <= centre_m + half_width_m);
                for (x, slot) in xs[lo..hi].iter().zip(&mut rocks[lo..hi]) {
                    let s = x - centre_m;
                    let bump = 0.5 * height_m * (1.0 + (PI * s / half_width_m).cos());
                    *slot = slot.max(bump);
                }
            }
            for (h, rock) in heights.iter_mut().zip(rocks) {
                *h += rock;
            }
        }
        let mut vertices = try_vec(xs.len(), "rough vertices")?;
        vertices.extend(xs.into_iter().zip(heights).map(|(x, h)| [x, h]));
        Ok(vertices)
    }
}

/// A stretch of ground with its own soil.
///
/// JSON example: `{"x_start_m": 2.0, "x_end_m": 3.5, "soil": {"preset": "regolith-simulant"}}`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SoilPatch {
    /// Start of the patch (inclusive), m. Required. Allowed [−1e6, 1e6].
    pub x_start_m: f64,
    /// End of the patch (exclusive), m. Required. Allowed (x_start_m, 1e6].
    pub x_end_m: f64,
    /// The patch's soil. Default `lunar-nominal`.
    #[serde(default)]
    pub soil: SoilSpec,
}

impl SoilPatch {
    /// Checks the interval and the soil, naming the field (prefixed by `path`, e.g.
    /// `"terrain.patches[0]"`).
    pub fn validate(&self, path: &str) -> Result<()> {
        let lim = COORDINATE_LIMIT_M;
        check_range(
            &join(path, "x_start_m"),
            self.x_start_m,
            -lim,
            true,
            lim,
            true,
        )?;
        check_range(
            &join(path, "x_end_m"),
            self.x_end_m,
            self.x_start_m,
            false,
            lim,
            true,
        )?;
        self.soil.resolve(&join(path, "soil")).map(|_| ())
    }
}

/// A terrain as written in a config: a shape, a base soil, soil patches and a resolution.
///
/// JSON example:
/// `{"profile": {"family": "slope", "angle_deg": 8}, "patches": [{"x_start_m": 3, "x_end_m": 4}]}`.
/// The shape sits in its own `profile` object (not flattened into this one) because serde's
/// `flatten` cannot be combined with `deny_unknown_fields`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct TerrainConfig {
    /// The height profile. Default `flat`.
    pub profile: TerrainFamily,
    /// The base soil, under every x that no patch covers. Default `lunar-nominal`.
    pub soil: SoilSpec,
    /// Soil patches, each overriding the soil on [x_start, x_end); where patches overlap the
    /// later one wins. Default none.
    pub patches: Vec<SoilPatch>,
    /// Sampling resolution of the `rough` family, m (other families use their exact vertices).
    /// Default 0.005. Allowed [1e-4, 0.5].
    pub resolution_m: f64,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            profile: TerrainFamily::Flat {},
            soil: SoilSpec::default(),
            patches: Vec::new(),
            resolution_m: DEFAULT_RESOLUTION_M,
        }
    }
}

impl TerrainConfig {
    /// Checks every field, naming the bad one (prefixed by `path`, e.g. `"terrain"` gives
    /// `terrain.profile.points[3]`).
    pub fn validate(&self, path: &str) -> Result<()> {
        check_range(
            &join(path, "resolution_m"),
            self.resolution_m,
            1e-4,
            true,
            0.5,
            true,
        )?;
        self.profile
            .validate(&join(path, "profile"), self.resolution_m)?;
        self.soil.resolve(&join(path, "soil"))?;
        for (i, patch) in self.patches.iter().enumerate() {
            patch.validate(&join(path, &format!("patches[{i}]")))?;
        }
        Ok(())
    }

    /// Validates the config (errors are prefixed `terrain`) and builds the terrain. `seed` drives
    /// the `rough` family and is ignored by the others.
    pub fn build(&self, seed: u64) -> Result<Terrain> {
        const PATH: &str = "terrain";
        self.validate(PATH)?;
        let soils = self.resolved_soils()?;
        let patches = self
            .patches
            .iter()
            .map(|p| (p.x_start_m, p.x_end_m))
            .collect();
        let (vertices, left_slope, right_slope) = self.profile.polyline(self.resolution_m, seed)?;
        Terrain::from_polyline(vertices, left_slope, right_slope, soils, patches)
    }

    /// The resolved soils (index 0 the base soil, then one per patch), errors prefixed
    /// `terrain`.
    fn resolved_soils(&self) -> Result<Vec<SoilParams>> {
        let mut soils = Vec::with_capacity(1 + self.patches.len());
        soils.push(self.soil.resolve("terrain.soil")?);
        for (i, patch) in self.patches.iter().enumerate() {
            soils.push(patch.soil.resolve(&format!("terrain.patches[{i}].soil"))?);
        }
        Ok(soils)
    }

    /// `built` (a terrain of a config with the same profile, resolution and patch intervals as
    /// this one) with this config's soils: the same terrain as [`Self::build`] with `built`'s
    /// seed, without sampling the profile again.
    pub(crate) fn rebuild_soils(&self, built: &Terrain) -> Result<Terrain> {
        self.validate("terrain")?;
        Ok(Terrain {
            soils: self.resolved_soils()?,
            ..built.clone()
        })
    }

    /// True when `other` builds the same profile as this config (its soils aside).
    pub(crate) fn same_shape(&self, other: &TerrainConfig) -> bool {
        self.profile == other.profile
            && self.resolution_m == other.resolution_m
            && self.patches.len() == other.patches.len()
            && self
                .patches
                .iter()
                .zip(&other.patches)
                .all(|(a, b)| a.x_start_m == b.x_start_m && a.x_end_m == b.x_end_m)
    }

    /// Memory the built terrain takes, bytes: [`BYTES_PER_VERTEX`] per polyline vertex (at most
    /// [`MAX_ROUGH_SAMPLES`] + 3 for a valid config), plus the soils and patches. An estimate
    /// from the config alone, within a few percent of the allocations, so that a caller can bound
    /// the memory of many terrains (a vector env's sub-envs) before building any.
    pub fn estimated_bytes(&self) -> usize {
        let vertices = self.profile.vertex_count(self.resolution_m);
        let patches = 1 + self.patches.len();
        std::mem::size_of::<Terrain>()
            + vertices.saturating_mul(BYTES_PER_VERTEX)
            + patches * (std::mem::size_of::<SoilParams>() + std::mem::size_of::<(f64, f64)>())
    }

    /// Parses a JSON terrain config (unknown fields are rejected, naming the field).
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| CoreError::ConfigParse(format!("terrain: {e}")))
    }
}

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
}

/// One straight piece of the profile, walked towards +x.
#[derive(Debug, Clone, Copy)]
struct Segment {
    /// Start point (x, z), m.
    start: [f64; 2],
    /// Unit direction from start to end (x component ≥ 0).
    dir: [f64; 2],
    /// Length, m.
    len_m: f64,
    /// Arc length of `start` along the profile from the first vertex, m.
    arc_start_m: f64,
}

impl Segment {
    fn new(start: [f64; 2], end: [f64; 2], arc_start_m: f64) -> Self {
        let d = sub(end, start);
        let len_m = dot(d, d).sqrt();
        let dir = if len_m > 0.0 {
            [d[0] / len_m, d[1] / len_m]
        } else {
            [1.0, 0.0]
        };
        Self {
            start,
            dir,
            len_m,
            arc_start_m,
        }
    }

    /// Outward (air-side) unit normal: the direction rotated by +90°. x never decreases along
    /// the profile, so it points up, or sideways on a vertical wall — towards the air.
    fn outward(&self) -> [f64; 2] {
        [-self.dir[1], self.dir[0]]
    }

    /// Closest point of the segment to `c`.
    fn foot(&self, c: [f64; 2]) -> Foot {
        let along_m = dot(sub(c, self.start), self.dir);
        let clamped = along_m.clamp(0.0, self.len_m);
        let point = [
            self.start[0] + clamped * self.dir[0],
            self.start[1] + clamped * self.dir[1],
        ];
        let gap = sub(c, point);
        Foot {
            along_m,
            point,
            distance_sq: dot(gap, gap),
            arc_m: self.arc_start_m + clamped,
        }
    }
}

/// Point of one segment closest to the wheel centre.
#[derive(Clone, Copy)]
struct Foot {
    /// Unclamped position of the perpendicular foot along the segment from its start, m.
    along_m: f64,
    /// The closest point (clamped to the segment), m.
    point: [f64; 2],
    /// Squared distance from the centre to `point`, m².
    distance_sq: f64,
    /// Arc length of `point` along the profile, m.
    arc_m: f64,
}

/// A local minimum of the centre-to-profile distance.
#[derive(Clone, Copy, Default)]
struct Candidate {
    point: [f64; 2],
    distance: f64,
    normal: [f64; 2],
    arc_m: f64,
}

/// How many contact candidates [`Terrain::wheel_contacts`] keeps from its first scan before it
/// falls back to scanning again for the second contact.
const KEPT_CANDIDATES: usize = 16;

/// Tolerance on the convexity test of a vertex (cross product of unit normals): below it the
/// vertex is treated as straight.
const STRAIGHT_TOLERANCE: f64 = 1e-12;

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// z component of the cross product a × b.
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Height of a straight extension from `(x0, h0)` with slope `s` at `x` (exact h0 when s = 0, so
/// an infinite x gives a finite height on flat ground).
fn extend(x0: f64, h0: f64, s: f64, x: f64) -> f64 {
    if s == 0.0 { h0 } else { h0 + (x - x0) * s }
}

impl Terrain {
    /// Flat ground (h = 0) of `lunar-nominal` soil.
    pub fn flat() -> Terrain {
        match Self::from_polyline(
            vec![[0.0, 0.0], [1.0, 0.0]],
            0.0,
            0.0,
            vec![SoilParams::default()],
            Vec::new(),
        ) {
            Ok(terrain) => terrain,
            // Two vertices: only an exhausted heap fails, and `vec!` would have aborted first.
            Err(e) => unreachable!("the flat terrain has two vertices: {e}"),
        }
    }

    /// Builds the terrain from a validated polyline (at least 2 vertices after removing
    /// consecutive duplicates, x non-decreasing, not all at one x). Its allocations are checked.
    fn from_polyline(
        mut vertices: Vec<[f64; 2]>,
        left_slope: f64,
        right_slope: f64,
        soils: Vec<SoilParams>,
        patches: Vec<(f64, f64)>,
    ) -> Result<Terrain> {
        vertices.dedup();
        let mut segments = try_vec(vertices.len().saturating_sub(1), "segments")?;
        let mut arc_m = 0.0;
        for pair in vertices.windows(2) {
            let segment = Segment::new(pair[0], pair[1], arc_m);
            arc_m += segment.len_m;
            segments.push(segment);
        }
        let unit = |slope: f64| {
            let norm = (1.0 + slope * slope).sqrt();
            [1.0 / norm, slope / norm]
        };
        let span_m = vertices[vertices.len() - 1][0] - vertices[0][0];
        let cells = segments.len().clamp(1, 1 << 22);
        let cell_m = if span_m > 0.0 {
            span_m / cells as f64
        } else {
            1.0
        };
        let mut terrain = Terrain {
            vertices,
            segments,
            left_slope,
            right_slope,
            left_dir: unit(left_slope),
            right_dir: unit(right_slope),
            cell_m,
            cell_first_segment: {
                let mut grid = try_vec(cells, "grid cells")?;
                grid.resize(cells, 0);
                grid
            },
            soils,
            patches,
        };
        // cell_first_segment[c] = the first segment whose end vertex maps to a cell ≥ c. Because
        // `cell_of` is monotone, a segment before it ends in an earlier cell, hence left of any
        // x in cell c, so it never lies under such an x.
        let mut filled = 0;
        for k in 0..terrain.segment_count() {
            let end_cell = terrain.cell_of(terrain.vertices[k + 1][0]);
            while filled <= end_cell && filled < cells {
                terrain.cell_first_segment[filled] = k;
                filled += 1;
            }
        }
        Ok(terrain)
    }

    /// Number of polyline segments (vertices − 1).
    fn segment_count(&self) -> usize {
        self.vertices.len() - 1
    }

    /// Grid cell of `x`, clamped to the grid (NaN maps to cell 0). Monotone in `x`.
    fn cell_of(&self, x: f64) -> usize {
        // `as usize` saturates: negative and NaN give 0.
        (((x - self.vertices[0][0]) / self.cell_m) as usize).min(self.cell_first_segment.len() - 1)
    }

    /// The first segment k whose end vertex is right of `x` (x_{k+1} > x), or the segment count
    /// if there is none.
    fn first_segment_ending_after(&self, x: f64) -> usize {
        let mut k = self.cell_first_segment[self.cell_of(x)];
        while k < self.segment_count() && self.vertices[k + 1][0] <= x {
            k += 1;
        }
        k
    }

    /// Height h(x) of the profile, m. Right-continuous: on a vertical wall it is the height at the
    /// wall's foot or top that continues to the right. NaN for NaN.
    pub fn height(&self, x_m: f64) -> f64 {
        let first = self.vertices[0];
        let last = self.vertices[self.vertices.len() - 1];
        if x_m.is_nan() {
            f64::NAN
        } else if x_m < first[0] {
            extend(first[0], first[1], self.left_slope, x_m)
        } else if x_m >= last[0] {
            extend(last[0], last[1], self.right_slope, x_m)
        } else {
            // x_k ≤ x < x_{k+1}, so the segment is not vertical.
            let k = self.first_segment_ending_after(x_m);
            let (a, b) = (self.vertices[k], self.vertices[k + 1]);
            a[1] + (b[1] - a[1]) * (x_m - a[0]) / (b[0] - a[0])
        }
    }

    /// Slope angle atan(dh/dx) of the profile at x, rad (positive uphill in +x). At a vertex it is
    /// the angle of the segment to the right. NaN for NaN.
    pub fn slope_angle(&self, x_m: f64) -> f64 {
        let first = self.vertices[0];
        let last = self.vertices[self.vertices.len() - 1];
        if x_m.is_nan() {
            f64::NAN
        } else if x_m < first[0] {
            self.left_slope.atan()
        } else if x_m >= last[0] {
            self.right_slope.atan()
        } else {
            let k = self.first_segment_ending_after(x_m);
            let (a, b) = (self.vertices[k], self.vertices[k + 1]);
            (b[1] - a[1]).atan2(b[0] - a[0])
        }
    }

    /// Highest point of the profile over the closed interval [x_lo, x_hi], m (the bounds may come
    /// in either order). Exact for the polyline: the maximum is at a bound or at a vertex.
    pub fn max_height(&self, x_lo_m: f64, x_hi_m: f64) -> f64 {
        let (lo, hi) = if x_lo_m <= x_hi_m {
            (x_lo_m, x_hi_m)
        } else {
            (x_hi_m, x_lo_m)
        };
        let mut max = self.height(lo).max(self.height(hi));
        let start = self.vertices.partition_point(|v| v[0] < lo);
        for v in self.vertices[start..].iter().take_while(|v| v[0] <= hi) {
            max = max.max(v[1]);
        }
        max
    }

    /// The polyline's vertices (x, z), m, x non-decreasing; the profile continues straight beyond
    /// the first and the last one. For plotting and inspection.
    pub fn vertices(&self) -> &[[f64; 2]] {
        &self.vertices
    }

    /// The resolved soils: index 0 is the base soil, then one per patch in config order.
    pub fn soils(&self) -> &[SoilParams] {
        &self.soils
    }

    /// Index into [`Terrain::soils`] of the soil under `x_m`: the last patch whose
    /// [x_start, x_end) holds x, else 0 (the base soil). Linear in the number of patches.
    pub fn soil_index(&self, x_m: f64) -> usize {
        self.patches
            .iter()
            .rposition(|&(start, end)| start <= x_m && x_m < end)
            .map_or(0, |i| i + 1)
    }

    /// Segment `j` of the extended polyline: j = 0 is the left extension, 1..=segments the
    /// polyline's segments, segments + 1 the right extension. The extensions are cut to reach
    /// 1 m past [lo, hi], which covers every point within r of a centre whose footprint is
    /// [lo, hi].
    fn virtual_segment(&self, j: usize, lo: f64, hi: f64) -> Segment {
        let count = self.segment_count();
        if j == 0 {
            let v = self.vertices[0];
            let len_m = ((v[0] - lo).max(0.0) + 1.0) / self.left_dir[0];
            Segment {
                start: [
                    v[0] - len_m * self.left_dir[0],
                    v[1] - len_m * self.left_dir[1],
                ],
                dir: self.left_dir,
                len_m,
                arc_start_m: -len_m,
            }
        } else if j <= count {
            self.segments[j - 1]
        } else {
            let last = self.segments[count - 1];
            Segment {
                start: self.vertices[count],
                dir: self.right_dir,
                len_m: ((hi - self.vertices[count][0]).max(0.0) + 1.0) / self.right_dir[0],
                arc_start_m: last.arc_start_m + last.len_m,
            }
        }
    }

    /// Range [j_lo, j_hi] of extended-polyline segments (see [`Terrain::virtual_segment`]) whose
    /// x-range overlaps [lo, hi].
    fn window(&self, lo: f64, hi: f64) -> (usize, usize) {
        let count = self.segment_count();
        let j_lo = if lo <= self.vertices[0][0] {
            0
        } else {
            self.first_segment_ending_after(lo) + 1
        };
        let mut j_hi = j_lo;
        // The start x of segment j (j ≥ 1) is vertices[j − 1].x.
        while j_hi <= count && self.vertices[j_hi][0] <= hi {
            j_hi += 1;
        }
        (j_lo, j_hi)
    }

    /// Calls `visit` with every local minimum of the centre-to-profile distance closer than
    /// `radius_m`, over segments [j_lo, j_hi], that lies on the air side (see the module docs).
    /// Allocates nothing.
    fn for_each_local_minimum(
        &self,
        (j_lo, j_hi): (usize, usize),
        (lo, hi): (f64, f64),
        c: [f64; 2],
        radius_m: f64,
        mut visit: impl FnMut(Candidate),
    ) {
        let radius_sq = radius_m * radius_m;
        let tiny = f64::EPSILON * radius_m;
        let mut prev: Option<(Segment, Foot)> = None;
        for j in j_lo..=j_hi {
            let seg = self.virtual_segment(j, lo, hi);
            let cur = seg.foot(c);
            // A vertex minimum: the previous segment is closest at its end, this one at its start.
            if let Some((prev_seg, p)) = prev
                && p.along_m >= prev_seg.len_m
                && cur.along_m <= 0.0
            {
                let gap = sub(c, seg.start);
                let distance_sq = dot(gap, gap);
                if distance_sq < radius_sq {
                    let distance = distance_sq.sqrt();
                    let (prev_out, cur_out) = (prev_seg.outward(), seg.outward());
                    if distance > tiny {
                        let normal = [gap[0] / distance, gap[1] / distance];
                        // At a convex vertex (the profile turns clockwise) the centres closest to
                        // the vertex from both sides lie in the air, in the wedge between the two
                        // outward normals; at a concave one they lie in the ground, so those are
                        // not contacts. A straight (collinear) vertex counts if c is above it.
                        let turn = cross(prev_out, cur_out);
                        if turn < -STRAIGHT_TOLERANCE
                            || (turn <= STRAIGHT_TOLERANCE && dot(normal, cur_out) >= 0.0)
                        {
                            visit(Candidate {
                                point: seg.start,
                                distance,
                                normal,
                                arc_m: seg.arc_start_m,
                            });
                        }
                    } else {
                        // The centre is on the vertex: the mean of the two outward normals.
                        let sum = [prev_out[0] + cur_out[0], prev_out[1] + cur_out[1]];
                        let len = dot(sum, sum).sqrt();
                        let normal = if len > 0.0 {
                            [sum[0] / len, sum[1] / len]
                        } else {
                            cur_out
                        };
                        visit(Candidate {
                            point: seg.start,
                            distance,
                            normal,
                            arc_m: seg.arc_start_m,
                        });
                    }
                }
            }
            // A perpendicular foot inside the segment, with c on its air side.
            if cur.along_m > 0.0 && cur.along_m < seg.len_m && cur.distance_sq < radius_sq {
                let outward = seg.outward();
                if dot(sub(c, cur.point), outward) >= 0.0 {
                    visit(Candidate {
                        point: cur.point,
                        distance: cur.distance_sq.sqrt(),
                        normal: outward,
                        arc_m: cur.arc_m,
                    });
                }
            }
            prev = Some((seg, cur));
        }
    }

    fn contact(&self, candidate: Candidate, penetration_m: f64) -> WheelContact {
        let n = candidate.normal;
        WheelContact {
            penetration_m,
            normal_w: n,
            tangent_w: [n[1], -n[0]],
            point_w: candidate.point,
            soil_index: self.soil_index(candidate.point[0]),
        }
    }

    /// Contacts of a wheel circle (centre (cx, cz), radius r, all m) with the profile.
    ///
    /// Writes up to [`MAX_CONTACTS`] separate contact regions into `out`, deepest first, and
    /// returns how many; entries past that count are reset to [`WheelContact::default`]. The
    /// algorithm (local minima of the centre-to-profile distance, merged into regions) and the
    /// deep case (centre below the surface: one contact with penetration r) are described in the
    /// module docs. Returns 0 for a non-finite centre or a radius that is not finite and positive.
    /// Allocates nothing.
    pub fn wheel_contacts(
        &self,
        center_x_m: f64,
        center_z_m: f64,
        radius_m: f64,
        out: &mut [WheelContact; MAX_CONTACTS],
    ) -> usize {
        let count = self.find_contacts(center_x_m, center_z_m, radius_m, out);
        for slot in &mut out[count..] {
            *slot = WheelContact::default();
        }
        count
    }

    fn find_contacts(
        &self,
        cx: f64,
        cz: f64,
        r: f64,
        out: &mut [WheelContact; MAX_CONTACTS],
    ) -> usize {
        if !(cx.is_finite() && cz.is_finite() && r.is_finite() && r > 0.0) {
            return 0;
        }
        let c = [cx, cz];
        let bounds = (cx - r, cx + r);
        let window = self.window(bounds.0, bounds.1);

        if cz < self.height(cx) {
            // Inside the ground: the closest surface point over the footprint (the segment under
            // cx is always in it), with its segment's outward normal.
            let mut best: Option<(Segment, Foot)> = None;
            for j in window.0..=window.1 {
                let seg = self.virtual_segment(j, bounds.0, bounds.1);
                let foot = seg.foot(c);
                if best.is_none_or(|(_, f)| foot.distance_sq < f.distance_sq) {
                    best = Some((seg, foot));
                }
            }
            return match best {
                Some((seg, foot)) => {
                    let candidate = Candidate {
                        point: foot.point,
                        distance: foot.distance_sq.sqrt(),
                        normal: seg.outward(),
                        arc_m: foot.arc_m,
                    };
                    out[0] = self.contact(candidate, r);
                    1
                }
                None => 0,
            };
        }

        // One scan finds the deepest minimum and keeps the first few; the second contact is then
        // picked from those, or by a second scan if they did not all fit (a long concave
        // stretch of a finely sampled profile can have a minimum on every segment).
        let mut first: Option<Candidate> = None;
        let mut kept = [Candidate::default(); KEPT_CANDIDATES];
        let mut kept_count = 0;
        let mut overflow = false;
        self.for_each_local_minimum(window, bounds, c, r, |cand| {
            if first.is_none_or(|f| cand.distance < f.distance) {
                first = Some(cand);
            }
            if kept_count < KEPT_CANDIDATES {
                kept[kept_count] = cand;
                kept_count += 1;
            } else {
                overflow = true;
            }
        });
        let Some(first) = first else {
            return 0;
        };
        out[0] = self.contact(first, r - first.distance);

        let min_separation_m = SECOND_CONTACT_MIN_SEPARATION * r;
        let max_cos = SECOND_CONTACT_MIN_ANGLE_DEG.to_radians().cos();
        let mut second: Option<Candidate> = None;
        let mut consider = |cand: Candidate| {
            if (cand.arc_m - first.arc_m).abs() > min_separation_m
                && dot(cand.normal, first.normal) < max_cos
                && second.is_none_or(|s| cand.distance < s.distance)
            {
                second = Some(cand);
            }
        };
        if overflow {
            self.for_each_local_minimum(window, bounds, c, r, &mut consider);
        } else {
            kept[..kept_count].iter().copied().for_each(&mut consider);
        }
        match second {
            Some(s) => {
                out[1] = self.contact(s, r - s.distance);
                2
            }
            None => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The grid lookup agrees with a brute-force search on an irregular profile, including
    /// points on vertices, between them and outside the grid.
    #[test]
    fn grid_lookup_matches_brute_force() {
        let points = vec![
            [-1.0, 0.0],
            [-0.99, 0.1],
            [0.0, 0.2],
            [0.001, -0.3],
            [3.0, 0.0],
            [3.5, 1.0],
        ];
        let t = Terrain::from_polyline(
            points.clone(),
            0.0,
            0.0,
            vec![SoilParams::default()],
            vec![],
        )
        .unwrap();
        let mut x = -2.0;
        while x < 4.0 {
            let want = (0..points.len() - 1)
                .find(|&k| points[k + 1][0] > x)
                .unwrap_or(points.len() - 1);
            assert_eq!(t.first_segment_ending_after(x), want, "x = {x}");
            x += 0.0007;
        }
        for p in &points {
            let want = (0..points.len() - 1)
                .find(|&k| points[k + 1][0] > p[0])
                .unwrap_or(points.len() - 1);
            assert_eq!(t.first_segment_ending_after(p[0]), want);
        }
    }

    /// Picks the contacts from every candidate by the documented rules, allocating freely.
    fn reference_contacts(t: &Terrain, c: [f64; 2], r: f64) -> (Vec<Candidate>, Vec<Candidate>) {
        let bounds = (c[0] - r, c[0] + r);
        let mut all = Vec::new();
        t.for_each_local_minimum(t.window(bounds.0, bounds.1), bounds, c, r, |k| all.push(k));
        let mut picked: Vec<Candidate> = Vec::new();
        for k in &all {
            if picked.first().is_none_or(|f| k.distance < f.distance) {
                picked = vec![*k];
            }
        }
        let first = picked[0];
        let max_cos = SECOND_CONTACT_MIN_ANGLE_DEG.to_radians().cos();
        let second = all
            .iter()
            .filter(|k| {
                (k.arc_m - first.arc_m).abs() > SECOND_CONTACT_MIN_SEPARATION * r
                    && dot(k.normal, first.normal) < max_cos
            })
            .fold(None::<Candidate>, |best, k| {
                if best.is_none_or(|b| k.distance < b.distance) {
                    Some(*k)
                } else {
                    best
                }
            });
        picked.extend(second);
        (all, picked)
    }

    /// A finely sampled arc barely wider than the wheel puts a minimum on every segment, more than
    /// `wheel_contacts` keeps; its fallback scan must pick what the rules pick.
    #[test]
    fn many_candidates_fall_back_to_a_second_scan() {
        let arc_radius_m = 0.151;
        let points: Vec<[f64; 2]> = (-60..=60)
            .map(|deg| {
                let a = f64::from(deg).to_radians();
                [arc_radius_m * a.sin(), arc_radius_m * (1.0 - a.cos())]
            })
            .collect();
        let t =
            Terrain::from_polyline(points, 0.0, 0.0, vec![SoilParams::default()], vec![]).unwrap();
        let (r, c) = (0.15, [0.001, arc_radius_m - 0.005]);
        let (all, picked) = reference_contacts(&t, c, r);
        assert!(all.len() > KEPT_CANDIDATES, "{} candidates", all.len());
        let mut out = [WheelContact::default(); MAX_CONTACTS];
        let n = t.wheel_contacts(c[0], c[1], r, &mut out);
        assert_eq!(n, picked.len());
        for (got, want) in out.iter().zip(&picked) {
            assert_eq!(got.point_w, want.point);
            assert_eq!(got.normal_w, want.normal);
            assert_eq!(got.penetration_m, r - want.distance);
        }
    }

    #[test]
    fn v_ditch_has_one_bottom_vertex() {
        // top width exactly 2 depth / tan(45°): bottom width 0.
        let cfg = TerrainConfig {
            profile: TerrainFamily::Ditch {
                start_m: 0.0,
                depth_m: 0.1,
                top_width_m: 0.2,
                wall_angle_deg: 45.0,
            },
            ..TerrainConfig::default()
        };
        let t = cfg.build(0).unwrap();
        assert_eq!(t.vertices().len(), 3);
        assert!((t.height(0.1) + 0.1).abs() < 1e-12);
    }
}
