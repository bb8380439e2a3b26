//! The scenario files shipped in `scenarios/` stay true to the code.

use exo_shared::Scenario;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap()
}

/// `scenarios/default.toml` documents every key with its default: it must parse to
/// exactly the built-in defaults, and it must name every key the code knows.
#[test]
fn default_toml_is_the_built_in_default_and_names_every_key() {
    let path = root().join("scenarios/default.toml");
    assert_eq!(Scenario::from_file(&path).unwrap(), Scenario::default());
    let text = std::fs::read_to_string(&path).unwrap();
    let full: toml::Table = toml::from_str(&Scenario::default().to_toml_string()).unwrap();
    let file: toml::Table = toml::from_str(&text).unwrap();
    fn keys(t: &toml::Table, prefix: &str, out: &mut Vec<String>) {
        for (k, v) in t {
            let name = format!("{prefix}{k}");
            match v {
                toml::Value::Table(sub) => keys(sub, &format!("{name}."), out),
                _ => out.push(name),
            }
        }
    }
    let (mut a, mut b) = (Vec::new(), Vec::new());
    keys(&full, "", &mut a);
    keys(&file, "", &mut b);
    a.sort();
    b.sort();
    assert_eq!(a, b, "scenarios/default.toml must list every key");
}

#[test]
fn every_variant_file_is_valid() {
    let dir = root().join("scenarios/variants");
    let mut n = 0;
    for entry in std::fs::read_dir(&dir).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().is_some_and(|e| e == "toml") {
            let s = Scenario::from_file(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert_ne!(s, Scenario::default(), "{} changes nothing", path.display());
            n += 1;
        }
    }
    assert!(n >= 5, "{n} variant files");
}
