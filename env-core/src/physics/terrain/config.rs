//! The terrain's configuration: the profile families with their parameters and defaults, soil
//! patches, and their checks.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::rock::{RockConfig, RockPatch, build_bedrock};
use super::{
    BYTES_PER_VERTEX, COORDINATE_LIMIT_M, DEFAULT_RESOLUTION_M, MAX_ROUGH_ROCKS, MAX_ROUGH_SAMPLES,
    Terrain, join, validate_interval,
};
use crate::error::{CoreError, Result, check_range};
use crate::physics::soil::{SoilParams, SoilSpec};

// Named only by the docs' links.
#[cfg(doc)]
use super::ROUGH_COMPONENTS;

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

const fn default_rigid_rock_fraction() -> f64 {
    0.0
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
        /// The step is rock (docs/physics.md, “Rigid obstacles”): its face and its top are a
        /// rigid ledge on the soil, embedded in it (its face goes on down below the surface), met
        /// through the hard contact of `terrain.rock`; the soil stays flat under it. Default
        /// false (a step of soil). A rigid step must rise (`height_m` > 0).
        #[serde(default, skip_serializing_if = "is_false")]
        #[schemars(extend("default" = false))]
        rigid: bool,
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
        /// Probability that a rock is rigid, dimensionless: a rigid rock is the same bump made of
        /// rock, embedded in the soil (docs/physics.md, “Rigid obstacles”), the others are bumps
        /// of soil. Each rock's draw comes from a generator of its own (stream 1 of the build
        /// seed), so the terrain's shape does not depend on it. Default 0 (every rock is soil).
        /// Allowed [0, 1].
        #[serde(
            default = "default_rigid_rock_fraction",
            skip_serializing_if = "is_zero"
        )]
        // schemars leaves out a default that `skip_serializing_if` would skip: state it.
        #[schemars(extend("default" = 0.0))]
        rigid_rock_fraction: f64,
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

// A config without rigid obstacles serialises as it did before they existed, so that the
// scenarios' fingerprints (and the suites pinned by them) do not move.
fn is_false(value: &bool) -> bool {
    !*value
}

fn is_zero(value: &f64) -> bool {
    *value == 0.0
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
                rigid,
            } => {
                check_range(&f("start_m"), start_m, -lim, true, lim, true)?;
                check_range(&f("height_m"), height_m, -1.0, true, 1.0, true)?;
                check_range(&f("face_angle_deg"), face_angle_deg, 0.0, false, 90.0, true)?;
                if rigid && height_m <= 0.0 {
                    return Err(CoreError::config(
                        f("height_m"),
                        format!(
                            "{height_m} with rigid = true: a rigid step must rise (height_m > 0); \
                             a step down onto soil is a step of soil"
                        ),
                    ));
                }
                Ok(())
            }
            Self::Rough {
                amplitude_m,
                wavelength_m,
                rocks_per_m,
                rock_height_m,
                rigid_rock_fraction,
                flat_start_m,
                length_m,
            } => {
                check_range(&f("amplitude_m"), amplitude_m, 0.0, true, 10.0, true)?;
                check_range(
                    &f("rigid_rock_fraction"),
                    rigid_rock_fraction,
                    0.0,
                    true,
                    1.0,
                    true,
                )?;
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
        validate_interval(path, self.x_start_m, self.x_end_m)?;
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
    /// Rock outcrops: bedrock flush with the surface over [x_start, x_end) (docs/physics.md,
    /// “Rigid obstacles”). Default none.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    #[schemars(extend("default" = []))]
    pub rock_patches: Vec<RockPatch>,
    /// The wheel–rock contact of every rigid obstacle (rigid steps, rigid rocks, outcrops).
    /// Default: its fields' defaults.
    #[serde(skip_serializing_if = "RockConfig::is_default")]
    pub rock: RockConfig,
}

impl Default for TerrainConfig {
    fn default() -> Self {
        Self {
            profile: TerrainFamily::Flat {},
            soil: SoilSpec::default(),
            patches: Vec::new(),
            resolution_m: DEFAULT_RESOLUTION_M,
            rock_patches: Vec::new(),
            rock: RockConfig::default(),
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
        for (i, patch) in self.rock_patches.iter().enumerate() {
            patch.validate(&join(path, &format!("rock_patches[{i}]")))?;
        }
        self.rock.validate(&join(path, "rock"))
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
        let (vertices, left_slope, right_slope, mut pieces) =
            self.profile.polyline(self.resolution_m, seed)?;
        let mut terrain =
            Terrain::from_polyline(vertices, left_slope, right_slope, soils, patches)?;
        for p in &self.rock_patches {
            pieces.push(terrain.outcrop(p.x_start_m, p.x_end_m));
        }
        terrain.bedrock = build_bedrock(&pieces, &terrain)?.map(Box::new);
        terrain.rock = self.rock;
        Ok(terrain)
    }

    /// The resolved soils (index 0 the base soil, then one per patch), errors prefixed
    /// `terrain`.
    pub(super) fn resolved_soils(&self) -> Result<Vec<SoilParams>> {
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
            rock: self.rock,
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
            && self.rock_patches == other.rock_patches
    }

    /// Memory the built terrain takes, bytes: [`BYTES_PER_VERTEX`] per polyline vertex (at most
    /// [`MAX_ROUGH_SAMPLES`] + 3 for a valid config), plus the soils and patches. An estimate
    /// from the config alone, within a few percent of the allocations (an upper bound for a
    /// terrain with rigid obstacles, whose bedrock is counted at its largest), so that a caller can bound
    /// the memory of many terrains (a vector env's sub-envs) before building any.
    pub fn estimated_bytes(&self) -> usize {
        let soil_vertices = self.profile.vertex_count(self.resolution_m);
        // An upper bound on the bedrock: the rigid rocks' samples and a wall's two vertices per
        // run of them (at most twice the profile's), and each outcrop's copy of the soil profile.
        let rigid = matches!(self.profile, TerrainFamily::Step { rigid: true, .. })
            || matches!(self.profile, TerrainFamily::Rough { rigid_rock_fraction, .. }
                if rigid_rock_fraction > 0.0);
        let pieces = 1 + self.rock_patches.len();
        let bedrock_vertices = if rigid || !self.rock_patches.is_empty() {
            soil_vertices.saturating_mul(pieces + 1) + 4 * pieces
        } else {
            0
        };
        let vertices = soil_vertices.saturating_add(bedrock_vertices);
        let patches = 1 + self.patches.len();
        std::mem::size_of::<Terrain>()
            + vertices.saturating_mul(BYTES_PER_VERTEX)
            + patches * (std::mem::size_of::<SoilParams>() + std::mem::size_of::<(f64, f64)>())
    }

    /// Puts into `value` (this config serialised) the fields a config leaves out at their
    /// defaults (the rigid obstacles' `rock`, `rock_patches`, a rough profile's
    /// `rigid_rock_fraction`, a step's `rigid`; each soil's `reload_stiffness_pa_m` and
    /// `slip_sinkage_exponent`), so that a
    /// dotted path to any of them resolves (live changes, randomisation ranges). Parsing the
    /// result gives this config back.
    pub fn fill_default_fields(value: &mut serde_json::Value) {
        let Some(terrain) = value.as_object_mut() else {
            return;
        };
        let fill_soil = |soil: Option<&mut serde_json::Value>| {
            if let Some(soil) = soil.and_then(|s| s.as_object_mut()) {
                for field in ["reload_stiffness_pa_m", "slip_sinkage_exponent"] {
                    soil.entry(field).or_insert(serde_json::Value::Null);
                }
            }
        };
        fill_soil(terrain.get_mut("soil"));
        if let Some(patches) = terrain.get_mut("patches").and_then(|p| p.as_array_mut()) {
            for patch in patches {
                fill_soil(patch.get_mut("soil"));
            }
        }
        terrain
            .entry("rock")
            .or_insert_with(|| serde_json::to_value(RockConfig::default()).unwrap_or_default());
        terrain
            .entry("rock_patches")
            .or_insert_with(|| serde_json::Value::Array(Vec::new()));
        if let Some(profile) = terrain.get_mut("profile").and_then(|p| p.as_object_mut()) {
            match profile.get("family").and_then(|f| f.as_str()) {
                Some("rough") => {
                    profile
                        .entry("rigid_rock_fraction")
                        .or_insert(serde_json::json!(0.0));
                }
                Some("step") => {
                    profile.entry("rigid").or_insert(serde_json::json!(false));
                }
                _ => {}
            }
        }
    }

    /// Parses a JSON terrain config (unknown fields are rejected, naming the field).
    pub fn from_json(text: &str) -> Result<Self> {
        serde_json::from_str(text).map_err(|e| CoreError::ConfigParse(format!("terrain: {e}")))
    }
}

/// Horizontal run of a ditch wall or a step's face, m: depth / tan(angle), exactly 0 for a
/// vertical wall (where tan(90°) in floating point would leave a 1e-17 m sliver).
pub(super) fn ditch_wall_run_m(depth_m: f64, wall_angle_deg: f64) -> f64 {
    if wall_angle_deg >= 90.0 {
        0.0
    } else {
        depth_m / wall_angle_deg.to_radians().tan()
    }
}

/// The first and last grid index strictly inside (flat_start, length) and the number of
/// vertices sampled (those, plus the exact vertices at both ends, plus one of slack).
pub(super) fn rough_grid(flat_start_m: f64, length_m: f64, resolution_m: f64) -> (i64, i64, usize) {
    let first = (flat_start_m / resolution_m).floor() as i64 + 1;
    let last = (length_m / resolution_m).ceil() as i64 - 1;
    (first, last, (last - first).max(0) as usize + 3)
}
