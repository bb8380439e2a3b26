use super::*;

fn spec(vary: &[&str]) -> SweepSpec {
    SweepSpec {
        base: Scenario::default(),
        controllers: vec![ControllerKind::Apc, ControllerKind::Lqr],
        patients: vec![0.35, 1.0],
        duration_s: Some(1.5),
        vary: vary.iter().map(|a| Vary::parse(a).unwrap()).collect(),
    }
}

#[test]
fn the_cross_product_has_the_product_of_the_lengths() {
    let c = cross_product(&[vec![1, 2, 3], vec![10, 20], vec![7]]);
    assert_eq!(c.len(), 6);
    assert_eq!(c[0], [1, 10, 7]);
    assert_eq!(c[1], [1, 20, 7]);
    assert_eq!(c[5], [3, 20, 7]);
    assert_eq!(cross_product::<i32>(&[]), vec![Vec::<i32>::new()]);
    assert!(cross_product(&[vec![1], vec![]]).is_empty());
}

#[test]
fn a_plan_has_one_run_per_combination_with_its_values_set_and_recorded() {
    let p = plan(&spec(&["plant.exo_mass_scale=[0.8, 1.0, 1.2]", "sensor.velocity=[\"exact\", \"dirty-derivative\"]"]))
        .unwrap();
    // 2 controllers × 2 patients × 3 × 2.
    assert_eq!(p.runs.len(), 24);
    assert_eq!(p.keys, ["plant.exo_mass_scale", "sensor.velocity"]);
    // Patients outermost, then the --vary lists in order, controllers innermost.
    let r = &p.runs[3];
    assert_eq!(r.scenario.run.controller, ControllerKind::Lqr);
    assert_eq!(r.scenario.run.patient, 0.35);
    assert_eq!(r.scenario.run.duration_s, 1.5);
    assert_eq!(r.scenario.plant.exo_mass_scale, 0.8);
    assert_eq!(r.scenario.sensor.velocity, exo_shared::params::VelocitySource::DirtyDerivative);
    let j = r.varied_json();
    assert_eq!(j["plant.exo_mass_scale"], serde_json::json!(0.8));
    assert_eq!(j["sensor.velocity"], serde_json::json!("dirty-derivative"));
    assert_eq!(p.runs[23].scenario.run.patient, 1.0);
    assert_eq!(p.runs[23].scenario.plant.exo_mass_scale, 1.2);
    // Everything else is the base scenario's.
    let mut expect = Scenario::default();
    expect.run.controller = ControllerKind::Lqr;
    expect.run.patient = 0.35;
    expect.run.duration_s = 1.5;
    expect.plant.exo_mass_scale = 0.8;
    expect.sensor.velocity = exo_shared::params::VelocitySource::DirtyDerivative;
    assert_eq!(r.scenario, expect);
}

#[test]
fn an_array_valued_key_takes_an_array_of_arrays() {
    let p = plan(&spec(&["observer.ell_1_s=[[50,50],[100, 200.5]]"])).unwrap();
    assert_eq!(p.runs.len(), 8);
    assert_eq!(p.runs[0].scenario.observer.ell_1_s, [50.0, 50.0]);
    assert_eq!(p.runs[2].scenario.observer.ell_1_s, [100.0, 200.5]);
    assert_eq!(p.runs[2].varied_json()["observer.ell_1_s"], serde_json::json!([100, 200.5]));
    assert_eq!(p.runs[2].varied_text(" "), "observer.ell_1_s=[100, 200.5]");
    // A flat array is a list of scalars: refused, with the hint.
    let e = plan(&spec(&["observer.ell_1_s=[50, 100]"])).unwrap_err();
    assert!(matches!(&e, SweepError::BadValue { key, value, .. } if key == "observer.ell_1_s" && value == "50"), "{e}");
    assert!(e.to_string().contains("array of arrays"), "{e}");
}

#[test]
fn a_value_in_a_leg_table_and_an_integer_for_a_float_work() {
    let p = plan(&spec(&["model.human.thigh_mass_kg=[9, 9.5]", "sensor.noise_seed=[1, 2]"])).unwrap();
    assert_eq!(p.runs[0].scenario.model.human.thigh_mass_kg, 9.0);
    assert_eq!(p.runs[0].scenario.model.human.shank_mass_kg, exo_shared::params::LegParams::HUMAN.shank_mass_kg);
    assert_eq!(p.runs[2].scenario.sensor.noise_seed, 2);
}

#[test]
fn the_dotted_setter_finds_keys_and_names_the_missing_part() {
    let mut t: toml::Table = toml::from_str(&Scenario::default().to_toml_string()).unwrap();
    set_key(&mut t, "plant.exo_mass_scale", toml::Value::Float(1.25)).unwrap();
    let s: Scenario = toml::Value::Table(t.clone()).try_into().unwrap();
    assert_eq!(s.plant.exo_mass_scale, 1.25);
    assert_eq!(set_key(&mut t, "plant.exo_mass", toml::Value::Float(1.0)).unwrap_err(), "no key `exo_mass` in `plant`");
    assert_eq!(set_key(&mut t, "plnt.exo_mass_scale", toml::Value::Float(1.0)).unwrap_err(), "no table `plnt`");
    assert_eq!(
        set_key(&mut t, "plant.exo_mass_scale.x", toml::Value::Float(1.0)).unwrap_err(),
        "`plant.exo_mass_scale` is a value, not a table"
    );
    assert_eq!(set_key(&mut t, "model.leg.x", toml::Value::Float(1.0)).unwrap_err(), "no table `model.leg` in `model`");
}

#[test]
fn bad_keys_and_values_are_refused_naming_them() {
    let err = |arg: &str| plan(&spec(&[arg])).unwrap_err();
    let e = err("plant.exo_mass=[1.0]");
    assert!(matches!(&e, SweepError::UnknownKey { key, .. } if key == "plant.exo_mass"), "{e}");
    let e = err("plant.exo_mass_scale=[1.0, \"heavy\"]");
    assert!(
        matches!(&e, SweepError::BadValue { key, value, .. } if key == "plant.exo_mass_scale" && value == "heavy"),
        "{e}"
    );
    let e = err("plant.exo_mass_scale=[1.0, -0.5]");
    assert!(e.to_string().starts_with("--vary plant.exo_mass_scale=-0.5: scenario key `plant.exo_mass_scale`"), "{e}");
    let e = err("sensor.velocity=[\"exact\", \"guess\"]");
    assert!(e.to_string().contains("guess"), "{e}");
    let e = err("run.patient=[0.5]");
    assert_eq!(e, SweepError::FlagKey { key: "run.patient".into(), flag: "--patients" });
    let e = plan(&spec(&["plant.exo_mass_scale=[1.0]", "plant.exo_mass_scale=[1.1]"])).unwrap_err();
    assert!(matches!(e, SweepError::DuplicateKey { .. }), "{e}");
    let p = |a: &str| Vary::parse(a).unwrap_err();
    assert!(matches!(p("plant.exo_mass_scale"), SweepError::MissingEquals { .. }));
    assert!(matches!(p("plant.exo_mass_scale=0.8"), SweepError::NotAnArray { .. }));
    assert!(matches!(p("plant.exo_mass_scale=[0.8"), SweepError::NotAnArray { .. }));
    assert!(matches!(p("plant.exo_mass_scale=[1]\nx = 2"), SweepError::NotAnArray { .. }));
    assert!(matches!(p("plant.exo_mass_scale=[]"), SweepError::EmptyList { .. }));
    assert!(matches!(p("plant.exo_mass_scale=[1.0, 1.0]"), SweepError::DuplicateValue { .. }));
    assert!(p("plant.exo_mass_scale=[]").to_string().starts_with("--vary plant.exo_mass_scale=[]"));
}

#[test]
fn values_fine_alone_but_not_together_name_the_combination() {
    // A 0.6 ms period takes the default 40 µs sub-step (15 per period) and 250 µs
    // divides the default 1 ms period, but 0.6 ms / 250 µs = 2.4 sub-steps.
    let e = plan(&spec(&["run.control_period_s=[1e-3, 6e-4]", "plant.substep_s=[4e-5, 2.5e-4]"])).unwrap_err();
    let SweepError::BadCombination { values, reason } = &e else { panic!("{e}") };
    assert_eq!(values, "run.control_period_s=6e-4, plant.substep_s=2.5e-4");
    assert!(reason.contains("plant.substep_s"), "{e}");
}

#[test]
fn controllers_and_patients_are_checked() {
    assert_eq!(parse_controllers("apc, lqr").unwrap(), [ControllerKind::Apc, ControllerKind::Lqr]);
    let e = parse_controllers("apc,pid").unwrap_err().to_string();
    assert!(e.contains("unknown controller `pid`") && e.starts_with("--controllers"), "{e}");
    assert!(parse_controllers("apc,apc").is_err() && parse_controllers("apc,").is_err());
    assert_eq!(parse_patients("0,0.5,1").unwrap(), [0.0, 0.5, 1.0]);
    assert!(parse_patients("0,1.5").unwrap_err().to_string().starts_with("--patients 1.5"));
    assert!(parse_patients("x").unwrap_err().to_string().starts_with("--patients x"));
    assert!(parse_patients("NaN").is_err() && parse_patients("0.5,0.5").is_err());
}

#[test]
fn parallel_results_come_back_in_order_and_every_one_is_reported() {
    let seen = Mutex::new(Vec::new());
    let (r, t) = run_parallel(7, 3, |i| i * i, |i, n, v| seen.lock().unwrap().push((i, n, *v)));
    assert_eq!(r, [0, 1, 4, 9, 16, 25, 36]);
    assert_eq!((t.runs, t.threads), (7, 3));
    let mut seen = seen.into_inner().unwrap();
    let mut counts: Vec<usize> = seen.iter().map(|s| s.1).collect();
    counts.sort_unstable();
    assert_eq!(counts, [1, 2, 3, 4, 5, 6, 7]);
    seen.sort_unstable();
    assert!(seen.iter().enumerate().all(|(i, s)| s.0 == i && s.2 == i * i));
    assert_eq!(run_parallel(2, 8, |i| i, |_, _, _| ()).1.threads, 2);
}

#[test]
fn values_print_short() {
    assert_eq!(value_text(&toml::Value::Float(1e-4)), "1e-4");
    assert_eq!(value_text(&toml::Value::Float(0.8)), "0.8");
    assert_eq!(value_text(&toml::Value::String("exact".into())), "exact");
    assert_eq!(json_text(&serde_json::json!([50, 1e-4])), "[50, 1e-4]");
    assert_eq!(json_text(&serde_json::json!(1.0)), "1");
}
