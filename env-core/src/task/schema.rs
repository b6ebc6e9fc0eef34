//! The JSON Schema of the scenario config, derived (schemars) from the same types and serde
//! attributes that parse it, so it cannot drift from what [`ScenarioConfig::from_json`] accepts.
//!
//! Each field's doc comment becomes its `description` (meaning, unit, `Default …`, `Allowed …`),
//! the container defaults become `default`, `deny_unknown_fields` becomes
//! `additionalProperties: false`, and the terrain's `family`-tagged variants a `oneOf`. Fields
//! whose unit is not in their name's suffix carry it under `x-unit`. The docs' configuration
//! reference (`docs/configuration.md`) is rendered from this schema.

use crate::task::scenario::ScenarioConfig;

/// The scenario config's JSON Schema (draft 2020-12) as a JSON value.
pub fn scenario_schema() -> serde_json::Value {
    serde_json::Value::from(schemars::schema_for!(ScenarioConfig))
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::Value;

    /// Every property of every object in the schema, as (path, property schema).
    fn properties<'a>(v: &'a Value, path: &str, out: &mut Vec<(String, &'a Value)>) {
        if let Some(props) = v.get("properties").and_then(Value::as_object) {
            for (k, p) in props {
                let here = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                out.push((here.clone(), p));
                properties(p, &here, out);
            }
        }
        for key in ["oneOf", "anyOf", "allOf"] {
            for sub in v.get(key).and_then(Value::as_array).into_iter().flatten() {
                properties(sub, path, out);
            }
        }
    }

    #[test]
    fn every_section_is_described_and_closed() {
        let schema = scenario_schema();
        let defs = schema["$defs"].as_object().unwrap();
        for name in [
            "RoverConfig",
            "Wheel",
            "TerrainConfig",
            "TerrainFamily",
            "SoilSpec",
            "SoilPatch",
            "ControlConfig",
            "ObservationConfig",
            "PrivilegedConfig",
            "NoiseConfig",
            "RewardConfig",
            "EpisodeConfig",
            "RandomizationConfig",
        ] {
            let def = &defs[name];
            assert!(
                def.get("description").is_some(),
                "{name} has no description"
            );
            if def.get("properties").is_some() {
                assert_eq!(def["additionalProperties"], Value::Bool(false), "{name}");
            }
        }
        // The root's defaults are the default scenario's.
        let default = serde_json::to_value(ScenarioConfig::default()).unwrap();
        for (k, v) in default.as_object().unwrap() {
            assert_eq!(&schema["properties"][k]["default"], v, "{k}");
        }
    }

    #[test]
    fn every_numeric_field_states_its_default_and_range() {
        // Our standard for config fields: meaning, unit, default and allowed range in the doc
        // comment (the unit is the name's suffix or `x-unit`; the rendered reference shows it).
        let schema = scenario_schema();
        let mut fields = Vec::new();
        for (name, def) in schema["$defs"].as_object().unwrap() {
            properties(def, name, &mut fields);
        }
        properties(&schema, "ScenarioConfig", &mut fields);
        let defs = schema["$defs"].as_object().unwrap();
        let is_section = |p: &Value| {
            p.get("$ref")
                .and_then(Value::as_str)
                .and_then(|r| defs.get(r.trim_start_matches("#/$defs/")))
                .is_some_and(|d| d.get("properties").is_some())
        };
        let mut missing = Vec::new();
        for (path, p) in &fields {
            let text = p.get("description").and_then(Value::as_str).unwrap_or("");
            if path.ends_with(".family") || is_section(p) {
                continue; // the variant's tag (described by the variant), or a whole section
            }
            let ty = p.get("type").map(|t| t.to_string()).unwrap_or_default();
            let numeric = ty.contains("number") || ty.contains("integer");
            if !text.contains("Default") && !text.contains("Required") && !text.contains("default")
            {
                missing.push(format!("{path}: no default"));
            }
            if numeric && !text.contains("Allowed") {
                missing.push(format!("{path}: no allowed range"));
            }
        }
        assert!(missing.is_empty(), "{missing:#?}");
    }
}
