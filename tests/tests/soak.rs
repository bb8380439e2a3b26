//! Soak mode (`services/supervise --soak`), 60 s in CI: the report gives misses by kind,
//! restarts and every process's memory, and the memory does not grow after warm-up.

use exo_tests::{bin, serial, spawn, unique_prefix};
use std::time::Duration;

#[test]
fn a_60_s_soak_reports_misses_restarts_and_memory_that_does_not_grow() {
    let _l = serial();
    let prefix = unique_prefix("soak");
    let work = std::env::temp_dir().join(format!("exo-aan-soak-{prefix}"));
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let out = work.join("run");
    let decl = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().join("services/pipeline.toml");
    let args: Vec<String> = [
        "--soak",
        "--duration-s",
        "60",
        "--prefix",
        &prefix,
        "--out",
        &out.display().to_string(),
        "--declaration",
        &decl.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let mut sv = spawn("supervisor", &bin("exo-supervisor"), &args, &work.join("supervisor.log"));
    let st = sv.wait_timeout(Duration::from_secs(180));
    let log = std::fs::read_to_string(work.join("supervisor.log")).unwrap_or_default();
    assert_eq!(st.and_then(|s| s.code()), Some(0), "{log}");
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["cycles"], 60_000);
    assert!(s["misses"].is_object() && s["restarts"].is_object(), "{s}");
    assert!(!out.join("trace.csv").exists(), "a soak writes no trace");
    for name in ["plant", "observer", "controller"] {
        let r = &s["soak"]["rss"][name];
        assert!(r["samples"].as_u64().unwrap() >= 50, "{name}: {r}");
        assert!(r["peak_kb"].as_u64().unwrap() > 1000, "{name}: {r}");
        let growth = r["growth_after_warmup_kb"].as_i64().unwrap();
        // A few pages of slack: the allocator may settle, nothing may accumulate.
        assert!(growth <= 256, "{name}: RSS grew by {growth} kB after warm-up: {r}");
    }
    assert!(log.contains("soak:"), "{log}");
    let _ = exo_shared::ipc::remove_run_leftovers(&prefix);
    std::fs::remove_dir_all(&work).unwrap();
}
