//! Scenario fields that may change on a live env (curriculum: the commanded speed, the terrain's
//! difficulty, the randomisation ranges, the reward weights), named by their dotted paths and
//! applied at the env's next reset ([`Env::set_next_scenario`](crate::env::Env::set_next_scenario)).
//!
//! A live field is one that neither sizes the env's buffers nor shapes its observation or action
//! spaces, which are fixed when the env is built: the rover, the control timing, the observation's
//! contents and normalisation, the tip-over pitch (the pitch's bounds) and the immobilised window
//! cannot change. The commanded speed can, within the bounds its observation component got at
//! construction (so that it is never clipped: build with the widest range a curriculum will use,
//! e.g. a `randomization.ranges` entry for it).
//!
//! The vector env's `get_attr` / `set_attr` over these paths are in [`crate::vec`] (attributes).

use serde_json::Value;

use crate::error::{CoreError, Result};
use crate::task::observation::VectorSpec;
use crate::task::scenario::{RANDOMISABLE_CONTROL, ScenarioConfig};

/// The scenario paths that may change on a live env: each names a field or a section (every
/// field under it). `randomization.ranges.<key>` sets one range (`[lo, hi]`, or `null` to remove
/// it); the key is any the scenario's randomisation accepts.
pub const LIVE_FIELDS: [&str; 9] = [
    "control.commanded_speed_m_s",
    "terrain",
    "reward",
    "episode.goal_distance_m",
    "episode.time_limit_s",
    "episode.immobile_distance_m",
    "observation.noise",
    "randomization",
    "start_x_m",
];

/// Whether `path` is, or lies under, one of the [`LIVE_FIELDS`].
pub fn is_live(path: &str) -> bool {
    LIVE_FIELDS
        .iter()
        .any(|p| path == *p || path.strip_prefix(p).is_some_and(|r| r.starts_with('.')))
}

const RANGES: &str = "randomization.ranges.";

fn to_value(scenario: &ScenarioConfig) -> Result<Value> {
    serde_json::to_value(scenario)
        .map_err(|e| CoreError::ConfigParse(format!("cannot serialise the scenario: {e}")))
}

/// The value at dotted `path` of `scenario` (`""` or `"scenario"`: the whole scenario; a
/// `randomization.ranges.<key>` path: that range, or null when the real-valued field `key` has
/// none). A path that names no field is an input error naming it and what there is: the
/// scenario's sections, or for a range, the ranges set (a range's key must be a real-valued
/// field, as [`ScenarioConfig::validate`] requires of the ranges).
pub fn get(scenario: &ScenarioConfig, path: &str) -> Result<Value> {
    if path.is_empty() || path == "scenario" {
        return to_value(scenario);
    }
    // Every field, also those the scenario's JSON leaves out at their defaults.
    let value = scenario.full_value()?;
    if let Some(key) = path.strip_prefix(RANGES) {
        let ranges = &scenario.randomization.ranges;
        if let Some(r) = ranges.get(key) {
            return Ok(serde_json::json!(r));
        }
        let real = key
            .split('.')
            .try_fold(&value, |v, k| v.as_object()?.get(k))
            .is_some_and(|v| v.is_f64() || v.is_null());
        if real {
            return Ok(Value::Null);
        }
        let set: Vec<&str> = ranges.keys().map(String::as_str).collect();
        return Err(CoreError::input(
            "name",
            format!(
                "`{path}`: `{key}` is not a real-valued field of the scenario, so it has no \
                 range (a range's key is the dotted path of a real-valued field, e.g. \
                 terrain.soil.cohesion_pa); the ranges set: {}",
                if set.is_empty() {
                    "none".to_string()
                } else {
                    set.join(", ")
                }
            ),
        ));
    }
    path.split('.')
        .try_fold(&value, |v, key| v.as_object()?.get(key))
        .cloned()
        .ok_or_else(|| {
            CoreError::input(
                "name",
                format!(
                    "`{path}` is not a field of the scenario (its sections: name, rover, terrain, \
                     start_x_m, control, observation, reward, episode, randomization)"
                ),
            )
        })
}

/// `current` with the field at `path` set to `value`, parsed and validated as a whole scenario
/// (bad values are [`CoreError::InvalidConfig`] / [`CoreError::ConfigParse`] naming the field),
/// refused unless `path` is live ([`LIVE_FIELDS`]) and the result fits `obs_spec`, the env's
/// observation layout ([`check_compatible`]).
pub fn with_field(
    current: &ScenarioConfig,
    path: &str,
    value: &Value,
    obs_spec: &VectorSpec,
) -> Result<ScenarioConfig> {
    if !is_live(path) {
        return Err(CoreError::config(
            path,
            format!(
                "cannot change on a live env (it sizes the env's buffers or shapes its spaces, \
                 fixed when the env is built: rebuild the env to change it); the fields that \
                 can change, at the next reset: {}",
                LIVE_FIELDS.join(", ")
            ),
        ));
    }
    let mut doc = current.full_value()?;
    if let Some(key) = path.strip_prefix(RANGES) {
        let ranges = doc
            .pointer_mut("/randomization/ranges")
            .and_then(Value::as_object_mut)
            .ok_or_else(|| CoreError::ConfigParse("the scenario has no ranges".into()))?;
        if value.is_null() {
            ranges.remove(key);
        } else {
            ranges.insert(key.to_string(), value.clone());
        }
    } else {
        // A field drawn at every reset would silently ignore the change: refuse it, naming the
        // range to change instead. (A change of a whole section keeps its drawn fields drawn.)
        if let Some(key) = current
            .randomization
            .ranges
            .keys()
            .find(|key| key.as_str() == path)
        {
            return Err(CoreError::config(
                path,
                format!(
                    "is drawn at every reset from randomization.ranges[\"{key}\"], which would \
                     override the change: set_attr(\"{RANGES}{key}\", [lo, hi]) changes its \
                     range (or null removes it first)"
                ),
            ));
        }
        let slot = path
            .split('.')
            .try_fold(&mut doc, |v, key| v.as_object_mut()?.get_mut(key))
            .ok_or_else(|| {
                CoreError::config(path, "is not a field of this scenario (check the spelling)")
            })?;
        *slot = value.clone();
    }
    let next = ScenarioConfig::from_json(&doc.to_string())?;
    check_compatible(current, &next, obs_spec)?;
    Ok(next)
}

/// `next` may replace `current` on a live env whose observation layout is `obs_spec`: they differ
/// only in [`LIVE_FIELDS`] (else a [`CoreError::InvalidConfig`] naming the first field that
/// differs), and the commanded speed's range over episodes lies within the bounds of its
/// observation component.
pub fn check_compatible(
    current: &ScenarioConfig,
    next: &ScenarioConfig,
    obs_spec: &VectorSpec,
) -> Result<()> {
    if let Some(path) = first_difference(&to_value(current)?, &to_value(next)?, "")
        && !is_live(&path)
    {
        return Err(CoreError::config(
            path,
            format!(
                "differs from the env's scenario but cannot change on a live env; the fields \
                 that can: {}",
                LIVE_FIELDS.join(", ")
            ),
        ));
    }
    let (lo, hi) = next.commanded_speed_range();
    if let Some(i) = obs_spec
        .components
        .iter()
        .position(|c| c.name == "commanded_speed")
    {
        let c = &obs_spec.components[i];
        let (b_lo, b_hi) = (obs_spec.physical(i, c.low), obs_spec.physical(i, c.high));
        let tol = 1e-12 * b_hi.abs();
        if lo < b_lo - tol || hi > b_hi + tol {
            return Err(CoreError::config(
                RANDOMISABLE_CONTROL,
                format!(
                    "[{lo}, {hi}] m/s over episodes is outside the bounds of the observation's \
                     commanded_speed, [{b_lo}, {b_hi}] m/s, fixed when the env was built (build \
                     it with the widest range a curriculum uses: randomization.ranges.\
                     \"{RANDOMISABLE_CONTROL}\")"
                ),
            ));
        }
    }
    Ok(())
}

/// The dotted path of the first field where `a` and `b` differ outside the live fields (None
/// when they agree there). A differing live section is not descended into.
fn first_difference(a: &Value, b: &Value, at: &str) -> Option<String> {
    if a == b || (!at.is_empty() && is_live(at)) {
        return None;
    }
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys = x.keys().chain(y.keys().filter(|k| !x.contains_key(*k)));
            for k in keys {
                let path = if at.is_empty() {
                    k.clone()
                } else {
                    format!("{at}.{k}")
                };
                let (va, vb) = (
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                );
                if let Some(p) = first_difference(va, vb, &path) {
                    return Some(p);
                }
            }
            None
        }
        _ => Some(at.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::task::observation::observation_spec;

    #[test]
    fn live_paths_and_their_prefixes() {
        assert!(is_live("control.commanded_speed_m_s"));
        assert!(is_live("terrain.profile.amplitude_m"));
        assert!(is_live("randomization.ranges.terrain.soil.cohesion_pa"));
        assert!(!is_live("control.physics_dt_s"));
        assert!(!is_live("terrainx"));
        assert!(!is_live("episode.tipover_pitch_deg"));
    }

    #[test]
    fn a_range_of_no_real_field_is_an_error_naming_the_ranges() {
        // rough draws its commanded speed and soil (task/scenario.rs); a field without a range
        // gives null, a path that names no real-valued field an error listing the ranges set.
        let sc = ScenarioConfig::builtin("rough").unwrap();
        let got = get(&sc, "randomization.ranges.control.commanded_speed_m_s").unwrap();
        assert_eq!(
            got,
            serde_json::json!(sc.randomization.ranges["control.commanded_speed_m_s"])
        );
        assert_eq!(
            get(&sc, "randomization.ranges.start_x_m").unwrap(),
            Value::Null
        );
        for typo in [
            "no_such_key",
            "terrain.soil.cohesion",
            "control.substeps",
            "terrain",
        ] {
            let err = get(&sc, &format!("randomization.ranges.{typo}"))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains(&format!("randomization.ranges.{typo}"))
                    && err.contains("control.commanded_speed_m_s"),
                "{err}"
            );
        }
    }

    #[test]
    fn a_fixed_field_is_refused_naming_the_live_ones() {
        let sc = ScenarioConfig::builtin("flat").unwrap();
        let spec = observation_spec(&sc);
        let err = with_field(&sc, "control.substeps", &serde_json::json!(5), &spec)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("control.substeps") && err.contains("reward"),
            "{err}"
        );
    }

    #[test]
    fn the_command_stays_within_its_observation_bounds() {
        // flat: a fixed command v gets the bounds [0.75 v, 1.25 v] (observation module docs).
        let sc = ScenarioConfig::builtin("flat").unwrap();
        let spec = observation_spec(&sc);
        let v = sc.control.commanded_speed_m_s;
        let ok = with_field(
            &sc,
            "control.commanded_speed_m_s",
            &serde_json::json!(1.2 * v),
            &spec,
        )
        .unwrap();
        assert_eq!(ok.control.commanded_speed_m_s, 1.2 * v);
        let err = with_field(
            &sc,
            "control.commanded_speed_m_s",
            &serde_json::json!(1.3 * v),
            &spec,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("commanded_speed"), "{err}");
    }

    #[test]
    fn a_field_drawn_at_every_reset_is_refused_naming_its_range() {
        // rough draws the commanded speed per reset (task/scenario.rs): a fixed value would be
        // overridden at the next reset, so the change is refused and points to the range.
        let sc = ScenarioConfig::builtin("rough").unwrap();
        assert!(
            sc.randomization
                .ranges
                .contains_key("control.commanded_speed_m_s")
        );
        let spec = observation_spec(&sc);
        let err = with_field(
            &sc,
            "control.commanded_speed_m_s",
            &serde_json::json!(0.05),
            &spec,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("randomization.ranges.control.commanded_speed_m_s"),
            "{err}"
        );
        let ok = with_field(
            &sc,
            "randomization.ranges.control.commanded_speed_m_s",
            &serde_json::json!([0.05, 0.06]),
            &spec,
        )
        .unwrap();
        assert_eq!(
            ok.randomization.ranges["control.commanded_speed_m_s"],
            [0.05, 0.06]
        );
    }
}
