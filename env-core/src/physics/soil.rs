//! Soil parameters for the Bekker/Wong–Reece wheel–soil model, and the named soil presets.
//!
//! A config names a preset and may override any field ([`SoilSpec`]); [`SoilSpec::resolve`] applies
//! the overrides and validates the result, naming the bad field and its allowed range.

use std::fmt;
use std::str::FromStr;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::error::{CoreError, Result, check_range};

/// Largest accepted cohesion c, Pa. Lunar regolith has 0.1–3 kPa (Lunar Sourcebook, table 9.11),
/// its simulants 0.2–2.4 kPa, dry sand about 1 kPa (Wong, table 2.3), so 3 kPa covers the soils a
/// lunar rover meets (the stiff clays of 4–70 kPa are out). It is also a stability bound: under
/// torques reversed at every 50 ms step the linearly implicit scheme chatters (wheel spins beyond
/// the motor's no-load speed) from about 12 kPa at a 5 ms step and 4.3 kPa at 20 ms, and with
/// φ = 55° from 5 kPa at 2.5 ms (measured on flat ground); 3 kPa with φ = 50° runs clean at every
/// step the soil-grip check ([`crate::physics::rover::RoverConfig::check_soil_spin_stability`]) accepts
/// (1, 1.5, 2.5, 3 and 4 ms measured on the flat, slope, ditch and rough scenarios).
pub const MAX_COHESION_PA: f64 = 3000.0;

/// Largest accepted internal friction angle φ, degrees. Lunar regolith runs to about 50° when
/// dense (Lunar Sourcebook, table 9.11), simulants to 47°, terrestrial soils lower. It is also a
/// stability bound: under torques reversed at every step the scheme chatters from about 68° at
/// a 5 ms step and 50° at 20 ms (measured on flat ground; see [`MAX_COHESION_PA`]).
pub const MAX_FRICTION_ANGLE_DEG: f64 = 50.0;

/// Parameters of one soil.
///
/// Pressure–sinkage (Bekker): p = (k_c/b + k_φ) zⁿ. Shear (Mohr–Coulomb with Janosi–Hanamoto
/// mobilisation): τ = (c + σ tan φ)(1 − e^(−|j|/K)). Stress distribution (Wong–Reece): the angle of
/// peak stress θm = (a0 + a1 λ) θ1. Slip-sinkage (off by default): n(λ) = n + n₁ |λ|. Defaults
/// are the `lunar-nominal` preset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SoilParams {
    /// Sinkage exponent n (dimensionless). Default 1.0. Allowed [0.1, 2]: Wong's table of Bekker
    /// parameters (*Theory of Ground Vehicles*, table 2.3) spans n = 0.11 (heavy clay) to 1.6
    /// (snow), lunar soil and its simulants fit n ≈ 0.8–1.2.
    pub sinkage_exponent: f64,
    /// Cohesive modulus of deformation k_c, N/m^(n+1). Default 1400. Allowed [−1e6, 1e6], with
    /// k_c/b + k_φ > 0 for the wheel it is used with: Wong's table spans 0.06 to 102 kN/m^(n+1)
    /// (some fits are negative), so ±1e6 leaves a margin of ten.
    pub k_c: f64,
    /// Frictional modulus of deformation k_φ, N/m^(n+2). Default 820 000. Allowed [0, 1e8]: Wong's
    /// table spans 66 kN/m^(n+2) (snow) to 5.9 MN/m^(n+2) (loam), lunar soil 0.82 MN/m^(n+2).
    pub k_phi: f64,
    /// Cohesion c, Pa. Default 170. Allowed [0, 3000] ([`MAX_COHESION_PA`]).
    pub cohesion_pa: f64,
    /// Internal friction angle φ, degrees. Default 35. Allowed [0, 50]
    /// ([`MAX_FRICTION_ANGLE_DEG`]).
    pub friction_angle_deg: f64,
    /// Shear deformation modulus K (Janosi–Hanamoto), m. Default 0.018. Allowed [1e-4, 0.5]:
    /// measured values run from about 1 mm (firm clay) to 50 mm (loose sand, snow); lunar soil
    /// 18 mm, Ishigami's simulant 36 mm.
    pub shear_modulus_m: f64,
    /// Wong–Reece coefficient a0 of the peak-stress angle θm = (a0 + a1 λ) θ1 (dimensionless).
    /// Default 0.40. With a1, a0 ± |a1| must lie in (0, 1) so θm stays inside the contact.
    pub a0: f64,
    /// Wong–Reece slip coefficient a1 of θm (dimensionless). Default 0.15.
    pub a1: f64,
    /// Rebound ratio κ of the exit angle θ2 = −acos(1 − κ z/r) (dimensionless; Ishigami uses about
    /// 0.9 at the rear of the wheel). Default 0, which gives θ2 = 0 (no rebound contact). Allowed
    /// [0, 1].
    pub rebound_ratio: f64,
    /// Elastic reload stiffness k_e of soil already compacted, per unit area, Pa/m: the slope of
    /// Wong's unloading–reloading line (*Theory of Ground Vehicles*, §2.4.3), the `elastic_K` of
    /// Chrono's Soil Contact Model. Used only with ruts ([`RoverConfig::ruts`]) and slip-sinkage
    /// ([`Self::slip_sinkage_exponent`]): a wheel in a rut of depth d, or in the hole it dug,
    /// reloads over a rebound depth p(d)/k_e. Default 4·10⁷ (Chrono's soft-soil
    /// value: 0.2 mm of rebound at the default rover's 10 mm static sinkage on `lunar-nominal`). Allowed [1e5, 1e10],
    /// and at least the virgin loading slope n (k_c/b + k_φ) zⁿ⁻¹ at the rut's depth (it is
    /// raised to that slope where lower, as Chrono's SCM does).
    ///
    /// [`RoverConfig::ruts`]: crate::physics::rover::RoverConfig::ruts
    pub reload_stiffness_pa_m: f64,
    /// Slip-sinkage coefficient n₁ (dimensionless): the sinkage exponent grows with the slip as
    /// n(λ) = n + n₁ |λ| (Ding, Gao, Deng & Tao 2010, *Wheel slip-sinkage and its prediction
    /// model of lunar rover*, J. Cent. South Univ. Technol. 17:129–135), so a wheel that spins
    /// digs in. Default 0 (off: the sinkage depends on the slip only through the shear). Allowed
    /// [0, 1.5], with n + n₁ ≤ 2.5; the rover takes it only where a wheel under its static load
    /// digs at most half its radius at full slip (`MAX_DIGGING_SINKAGE_RATIO` of
    /// [`crate::physics::rover`]). `slip-sinkage` values fitted to Ding et al.'s measurements:
    /// docs/validation.md.
    #[serde(default)]
    pub slip_sinkage_exponent: f64,
}

/// Default of [`SoilParams::reload_stiffness_pa_m`], Pa/m (Chrono SCM's soft soil).
pub const DEFAULT_RELOAD_STIFFNESS_PA_M: f64 = 4e7;

impl Default for SoilParams {
    fn default() -> Self {
        SoilPreset::LunarNominal.params()
    }
}

impl SoilParams {
    /// Internal friction angle φ in radians.
    pub fn friction_angle_rad(&self) -> f64 {
        self.friction_angle_deg.to_radians()
    }

    /// Checks every field's range, naming the field (prefixed by `path`, e.g. `"soil"`).
    pub fn validate(&self, path: &str) -> Result<()> {
        let f = |name: &str| {
            if path.is_empty() {
                name.to_string()
            } else {
                format!("{path}.{name}")
            }
        };
        check_range(
            &f("sinkage_exponent"),
            self.sinkage_exponent,
            0.1,
            true,
            2.0,
            true,
        )?;
        check_range(&f("k_c"), self.k_c, -1e6, true, 1e6, true)?;
        check_range(&f("k_phi"), self.k_phi, 0.0, true, 1e8, true)?;
        check_range(
            &f("cohesion_pa"),
            self.cohesion_pa,
            0.0,
            true,
            MAX_COHESION_PA,
            true,
        )?;
        check_range(
            &f("friction_angle_deg"),
            self.friction_angle_deg,
            0.0,
            true,
            MAX_FRICTION_ANGLE_DEG,
            true,
        )?;
        check_range(
            &f("shear_modulus_m"),
            self.shear_modulus_m,
            1e-4,
            true,
            0.5,
            true,
        )?;
        check_range(&f("a0"), self.a0, 0.0, false, 1.0, false)?;
        check_range(&f("a1"), self.a1, -1.0, false, 1.0, false)?;
        if self.a0 - self.a1.abs() <= 0.0 || self.a0 + self.a1.abs() >= 1.0 {
            return Err(CoreError::config(
                f("a1"),
                format!(
                    "a0 ± |a1| = [{}, {}] must lie inside (0, 1) so that the peak-stress angle \
                     θm = (a0 + a1 λ) θ1 stays inside the contact for every slip λ in [-1, 1]",
                    self.a0 - self.a1.abs(),
                    self.a0 + self.a1.abs()
                ),
            ));
        }
        check_range(
            &f("rebound_ratio"),
            self.rebound_ratio,
            0.0,
            true,
            1.0,
            true,
        )?;
        check_range(
            &f("reload_stiffness_pa_m"),
            self.reload_stiffness_pa_m,
            1e5,
            true,
            1e10,
            true,
        )?;
        check_range(
            &f("slip_sinkage_exponent"),
            self.slip_sinkage_exponent,
            0.0,
            true,
            1.5,
            true,
        )?;
        if self.sinkage_exponent + self.slip_sinkage_exponent > 2.5 {
            return Err(CoreError::config(
                f("slip_sinkage_exponent"),
                format!(
                    "{} with sinkage_exponent = {}: the exponent at full slip, n + n₁ = {}, must \
                     be at most 2.5",
                    self.slip_sinkage_exponent,
                    self.sinkage_exponent,
                    self.sinkage_exponent + self.slip_sinkage_exponent
                ),
            ));
        }
        Ok(())
    }
}

/// The named soils (their sources in `docs/physics.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "kebab-case")]
pub enum SoilPreset {
    /// The paper's lunar soil (Lunar Sourcebook values): n = 1, k_c = 1400, k_φ = 820 000,
    /// c = 170 Pa, φ = 35°, with K = 0.018 m, a0 = 0.40, a1 = 0.15 (not in the paper; the values
    /// commonly used with this soil). The default.
    #[default]
    LunarNominal,
    /// Lunar regolith simulant of Ishigami et al. (2007), J. Field Robotics 24(3): n = 1,
    /// k_c = 1370, k_φ = 814 000, c = 800 Pa, φ = 37.2°, K = 0.036 m, a0 = 0.40, a1 = 0.15.
    RegolithSimulant,
}

impl SoilPreset {
    /// Every preset, in the order the docs list them.
    pub const ALL: [SoilPreset; 2] = [SoilPreset::LunarNominal, SoilPreset::RegolithSimulant];

    /// The preset's config name (`lunar-nominal`, `regolith-simulant`).
    pub fn name(self) -> &'static str {
        match self {
            SoilPreset::LunarNominal => "lunar-nominal",
            SoilPreset::RegolithSimulant => "regolith-simulant",
        }
    }

    /// The preset's parameters.
    pub fn params(self) -> SoilParams {
        match self {
            SoilPreset::LunarNominal => SoilParams {
                sinkage_exponent: 1.0,
                k_c: 1400.0,
                k_phi: 820_000.0,
                cohesion_pa: 170.0,
                friction_angle_deg: 35.0,
                shear_modulus_m: 0.018,
                a0: 0.40,
                a1: 0.15,
                rebound_ratio: 0.0,
                reload_stiffness_pa_m: DEFAULT_RELOAD_STIFFNESS_PA_M,
                slip_sinkage_exponent: 0.0,
            },
            SoilPreset::RegolithSimulant => SoilParams {
                sinkage_exponent: 1.0,
                k_c: 1370.0,
                k_phi: 814_000.0,
                cohesion_pa: 800.0,
                friction_angle_deg: 37.2,
                shear_modulus_m: 0.036,
                a0: 0.40,
                a1: 0.15,
                rebound_ratio: 0.0,
                reload_stiffness_pa_m: DEFAULT_RELOAD_STIFFNESS_PA_M,
                slip_sinkage_exponent: 0.0,
            },
        }
    }
}

impl fmt::Display for SoilPreset {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SoilPreset {
    type Err = CoreError;

    fn from_str(s: &str) -> Result<Self> {
        Self::ALL
            .into_iter()
            .find(|p| p.name() == s)
            .ok_or_else(|| {
                let known: Vec<_> = Self::ALL.iter().map(|p| p.name()).collect();
                CoreError::config(
                    "soil.preset",
                    format!(
                        "unknown soil preset {s:?}; known presets: {}",
                        known.join(", ")
                    ),
                )
            })
    }
}

/// A soil as written in a config: a preset plus optional per-field overrides.
///
/// JSON example: `{"preset": "regolith-simulant", "cohesion_pa": 600}`. Unknown fields are rejected.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct SoilSpec {
    /// The preset the overrides apply to: `lunar-nominal` or `regolith-simulant`. Default
    /// `lunar-nominal`.
    pub preset: SoilPreset,
    /// Sinkage exponent n of Bekker's pressure–sinkage law, dimensionless. Default: the preset's
    /// (1.0 for both presets). Allowed [0.1, 2] (Wong's table spans 0.11 for heavy clay to 1.6
    /// for snow; lunar soil fits n ≈ 0.8–1.2).
    pub sinkage_exponent: Option<f64>,
    /// Cohesive modulus of deformation k_c, N/m^(n+1). Default: the preset's (1400 lunar-nominal,
    /// 1370 regolith-simulant). Allowed [−1e6, 1e6], with k_c/b + k_φ > 0 for the wheel.
    #[schemars(extend("x-unit" = "N/m^(n+1)"))]
    pub k_c: Option<f64>,
    /// Frictional modulus of deformation k_φ, N/m^(n+2). Default: the preset's (820 000
    /// lunar-nominal, 814 000 regolith-simulant). Allowed [0, 1e8].
    #[schemars(extend("x-unit" = "N/m^(n+2)"))]
    pub k_phi: Option<f64>,
    /// Cohesion c, Pa. Default: the preset's (170 lunar-nominal, 800 regolith-simulant). Allowed
    /// [0, 3000] (lunar regolith has 0.1–3 kPa).
    pub cohesion_pa: Option<f64>,
    /// Internal friction angle φ, degrees. Default: the preset's (35 lunar-nominal, 37.2
    /// regolith-simulant). Allowed [0, 50] (dense lunar regolith reaches about 50°).
    pub friction_angle_deg: Option<f64>,
    /// Shear deformation modulus K of the Janosi–Hanamoto shear law, m. Default: the preset's
    /// (0.018 lunar-nominal, 0.036 regolith-simulant). Allowed [1e-4, 0.5].
    pub shear_modulus_m: Option<f64>,
    /// Coefficient a0 of the peak-stress angle θm = (a0 + a1 λ) θ1, dimensionless. Default: the
    /// preset's (0.40). Allowed (0, 1), with a0 ± |a1| inside (0, 1).
    pub a0: Option<f64>,
    /// Slip coefficient a1 of the peak-stress angle θm = (a0 + a1 λ) θ1, dimensionless. Default:
    /// the preset's (0.15). Allowed (−1, 1), with a0 ± |a1| inside (0, 1).
    pub a1: Option<f64>,
    /// Rebound ratio κ of the exit angle θ2 = −acos(1 − κ z/r), dimensionless. Default: the
    /// preset's (0: θ2 = 0, no rebound contact). Allowed [0, 1] (Ishigami uses about 0.9).
    pub rebound_ratio: Option<f64>,
    /// Elastic reload stiffness k_e of compacted soil, Pa/m, the slope of the reload line of a
    /// wheel in a rut or in the hole it dug (used only with `rover.ruts` and slip-sinkage). Default: the preset's (4·10⁷, Chrono SCM's
    /// soft soil, for both presets). Allowed [1e5, 1e10].
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("x-unit" = "Pa/m", "default" = null))]
    pub reload_stiffness_pa_m: Option<f64>,
    /// Slip-sinkage coefficient n₁ of the slip-dependent sinkage exponent n(λ) = n + n₁ |λ| (Ding
    /// et al. 2010), dimensionless. Default 0 (off). Allowed [0, 1.5], with n + n₁ ≤ 2.5, and in
    /// the rover only where a wheel under its static load digs at most half its radius at full
    /// slip (docs/physics.md, “Slip-sinkage”). The value fitted to Ding et al.'s smooth-wheel
    /// test for the default wheel is 0.78 on `lunar-nominal` and 0.79 on `regolith-simulant`
    /// (docs/validation.md, "Slip-sinkage").
    #[serde(skip_serializing_if = "Option::is_none")]
    #[schemars(extend("default" = null))]
    pub slip_sinkage_exponent: Option<f64>,
}

impl SoilSpec {
    /// The preset's parameters with the overrides applied, validated (errors are prefixed `path`).
    pub fn resolve(&self, path: &str) -> Result<SoilParams> {
        let mut p = self.preset.params();
        let set = |dst: &mut f64, src: Option<f64>| {
            if let Some(v) = src {
                *dst = v;
            }
        };
        set(&mut p.sinkage_exponent, self.sinkage_exponent);
        set(&mut p.k_c, self.k_c);
        set(&mut p.k_phi, self.k_phi);
        set(&mut p.cohesion_pa, self.cohesion_pa);
        set(&mut p.friction_angle_deg, self.friction_angle_deg);
        set(&mut p.shear_modulus_m, self.shear_modulus_m);
        set(&mut p.a0, self.a0);
        set(&mut p.a1, self.a1);
        set(&mut p.rebound_ratio, self.rebound_ratio);
        set(&mut p.reload_stiffness_pa_m, self.reload_stiffness_pa_m);
        set(&mut p.slip_sinkage_exponent, self.slip_sinkage_exponent);
        p.validate(path)?;
        Ok(p)
    }

    /// Parses a JSON soil spec (a preset name as a bare JSON string is accepted too).
    pub fn from_json(text: &str) -> Result<Self> {
        if let Ok(name) = serde_json::from_str::<String>(text) {
            return Ok(Self {
                preset: name.parse()?,
                ..Self::default()
            });
        }
        serde_json::from_str(text).map_err(|e| CoreError::ConfigParse(format!("soil: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_is_lunar_nominal_and_valid() {
        assert_eq!(SoilParams::default(), SoilPreset::LunarNominal.params());
        for p in SoilPreset::ALL {
            p.params().validate("soil").unwrap();
            assert_eq!(p.name().parse::<SoilPreset>().unwrap(), p);
        }
    }

    #[test]
    fn friction_angle_of_90_degrees_is_rejected_with_its_path() {
        let spec = SoilSpec {
            friction_angle_deg: Some(90.0),
            ..SoilSpec::default()
        };
        let err = spec.resolve("soil").unwrap_err().to_string();
        assert!(err.contains("soil.friction_angle_deg"), "{err}");
        assert!(err.contains("[0, 50]"), "{err}");
    }

    #[test]
    fn overrides_apply_to_the_named_preset() {
        let spec =
            SoilSpec::from_json(r#"{"preset": "regolith-simulant", "cohesion_pa": 600}"#).unwrap();
        let p = spec.resolve("soil").unwrap();
        assert_eq!(p.cohesion_pa, 600.0);
        assert_eq!(p.k_phi, 814_000.0);
    }

    #[test]
    fn unknown_fields_and_presets_are_rejected() {
        let err = SoilSpec::from_json(r#"{"cohesion": 600}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("unknown field `cohesion`"), "{err}");
        let err = SoilSpec::from_json(r#""mars""#).unwrap_err().to_string();
        assert!(err.contains("lunar-nominal, regolith-simulant"), "{err}");
    }

    #[test]
    fn peak_angle_coefficients_must_keep_theta_m_inside_the_contact() {
        let p = SoilParams {
            a0: 0.9,
            a1: 0.15,
            ..SoilParams::default()
        };
        let err = p.validate("soil").unwrap_err().to_string();
        assert!(err.contains("soil.a1"), "{err}");
    }
}
