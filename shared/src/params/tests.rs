use super::*;
use crate::model::anthropometry::{Anthropometry, Sex};

#[test]
fn empty_file_gives_the_documented_defaults() {
    let s = Scenario::from_toml_str("", "<empty>").unwrap();
    assert_eq!(s, Scenario::default());
    assert_eq!(s.steps(), 10_000);
    assert_eq!(s.substeps(), 25);
}

#[test]
fn unknown_key_is_rejected_with_its_name() {
    let err = Scenario::from_toml_str("[model.human]\nthigh_mass = 3.0\n", "t").unwrap_err();
    assert!(err.to_string().contains("thigh_mass"), "{err}");
}

#[test]
fn negative_mass_is_rejected_with_its_key() {
    let err = Scenario::from_toml_str("[model.exo]\nthigh_mass_kg = -1.0\n", "t").unwrap_err();
    match err {
        ScenarioError::Invalid { key, .. } => assert_eq!(key, "model.exo.thigh_mass_kg"),
        other => panic!("{other}"),
    }
}

#[test]
fn a_partial_leg_table_keeps_the_other_table_2_values() {
    let s = Scenario::from_toml_str("[model.human]\nthigh_mass_kg = 9.5\n", "t").unwrap();
    assert_eq!(s.model.human.thigh_mass_kg, 9.5);
    assert_eq!(s.model.human.shank_mass_kg, LegParams::HUMAN.shank_mass_kg);
    assert_eq!(s.model.exo, LegParams::EXO);
}

#[test]
fn a_budget_as_long_as_the_period_is_refused() {
    let err = Scenario::from_toml_str("[pipeline]\ncommand_budget_us = 1000\n", "t").unwrap_err();
    assert!(err.to_string().contains("pipeline.command_budget_us"), "{err}");
}

#[test]
fn round_trips_through_toml() {
    let s = Scenario::default();
    let back = Scenario::from_toml_str(&s.to_toml_string(), "rt").unwrap();
    assert_eq!(s, back);
}

const MALE_73: &str = "[model.human]\nbody_mass_kg = 73.0\nheight_m = 1.741\nsex = \"male\"\n";

#[test]
fn a_wearer_from_anthropometry_is_derived_from_de_leva() {
    let s = Scenario::from_toml_str(MALE_73, "t").unwrap();
    let a = Anthropometry { body_mass_kg: 73.0, height_m: 1.741, sex: Sex::Male };
    assert_eq!(s.model.human_anthropometry(), Some(a));
    assert_eq!(s.model.human, a.leg());
    assert_eq!(s.model.exo, LegParams::EXO);
    assert_eq!(Scenario::default().model.human_anthropometry(), None);
    let mut d = Scenario::default();
    d.model.set_human_anthropometry(a);
    assert_eq!(d, s);
}

#[test]
fn an_anthropometric_wearer_round_trips_in_that_form() {
    let s = Scenario::from_toml_str(MALE_73, "t").unwrap();
    let text = s.to_toml_string();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let human = table["model"]["human"].as_table().unwrap();
    let mut keys: Vec<&str> = human.keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["body_mass_kg", "height_m", "sex"], "{text}");
    let back = Scenario::from_toml_str(&text, "rt").unwrap();
    assert_eq!(back, s);
    assert_eq!(back.to_toml_string(), text);
    // A leg changed after the derivation is written as the values it now has.
    let mut edited = s.clone();
    edited.model.human.thigh_mass_kg += 1.0;
    let back = Scenario::from_toml_str(&edited.to_toml_string(), "rt").unwrap();
    assert_eq!(back.model.human, edited.model.human);
    assert_eq!(back.model.human_anthropometry(), None);
}

#[test]
fn the_default_scenario_serialises_as_before() {
    let text = Scenario::default().to_toml_string();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let human: LegParams = table["model"]["human"].clone().try_into().unwrap();
    assert_eq!(human, LegParams::HUMAN);
    assert!(!text.contains("body_mass_kg"), "{text}");
}

#[test]
fn both_forms_at_once_are_refused_naming_the_keys() {
    let text = "[model.human]\nbody_mass_kg = 73.0\nheight_m = 1.741\nsex = \"male\"\nshank_mass_kg = 4.0\n";
    let err = Scenario::from_toml_str(text, "t").unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ScenarioError::Parse { .. }), "{msg}");
    for key in ["body_mass_kg", "height_m", "sex", "shank_mass_kg"] {
        let key = format!("model.human.{key}");
        assert!(msg.contains(&key), "{key}: {msg}");
    }
}

#[test]
fn an_incomplete_anthropometry_names_what_is_missing() {
    for (text, missing, given) in [
        ("body_mass_kg = 70.0\nsex = \"female\"\n", "model.human.height_m` missing", "body_mass_kg ="),
        ("height_m = 1.7\nsex = \"female\"\n", "model.human.body_mass_kg` missing", "height_m ="),
        ("body_mass_kg = 70.0\nheight_m = 1.7\n", "model.human.sex` missing", "sex ="),
    ] {
        let err = Scenario::from_toml_str(&format!("[model.human]\n{text}"), "t").unwrap_err();
        assert!(err.to_string().contains(missing), "{given}: {err}");
    }
    let err =
        Scenario::from_toml_str("[model.human]\nbody_mass_kg = 70.0\nheight_m = 1.7\nsex = \"x\"\n", "t").unwrap_err();
    assert!(err.to_string().contains("unknown variant `x`"), "{err}");
}

#[test]
fn anthropometry_out_of_range_is_refused_with_its_key() {
    for (mass, height, key) in [
        (19.0, 1.7, "model.human.body_mass_kg"),
        (251.0, 1.7, "model.human.body_mass_kg"),
        (f64::NAN, 1.7, "model.human.body_mass_kg"),
        (70.0, 0.9, "model.human.height_m"),
        (70.0, 2.4, "model.human.height_m"),
    ] {
        let text = format!("[model.human]\nbody_mass_kg = {mass:?}\nheight_m = {height:?}\nsex = \"male\"\n");
        match Scenario::from_toml_str(&text.replace("NaN", "nan"), "t").unwrap_err() {
            ScenarioError::Invalid { key: k, .. } => assert_eq!(k, key),
            other => panic!("{other}"),
        }
    }
}

#[test]
fn the_exo_table_refuses_anthropometry() {
    for key in ["body_mass_kg = 70.0", "height_m = 1.7", "sex = \"male\""] {
        let err = Scenario::from_toml_str(&format!("[model.exo]\n{key}\n"), "t").unwrap_err();
        let name = key.split(' ').next().unwrap();
        assert!(err.to_string().contains(&format!("unknown field `{name}`")), "{err}");
    }
}

#[test]
fn substep_must_divide_the_period() {
    let err = Scenario::from_toml_str("[plant]\nsubstep_s = 3e-4\n", "t").unwrap_err();
    assert!(err.to_string().contains("plant.substep_s"), "{err}");
}

/// The estimator's bandwidths are bounded by the control rate only where it runs: at
/// 250 Hz the default 150 Hz exoskeleton filter is past the Nyquist frequency (125 Hz),
/// which refuses `apc-robust` (naming the key) but not the paper's APC, which has no
/// estimator.
#[test]
fn the_estimators_bandwidths_bind_only_the_laws_that_use_it() {
    let slow = "[run]\ncontrol_period_s = 0.004\n";
    Scenario::from_toml_str(slow, "t").unwrap();
    let err = Scenario::from_toml_str(&format!("{slow}controller = \"apc-robust\"\n"), "t").unwrap_err();
    assert!(err.to_string().contains("estimator.exo_bandwidth_hz"), "{err}");
}
