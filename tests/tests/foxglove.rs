//! `exo-monitor foxglove` against the real pipeline, watched by a test client that speaks
//! the Foxglove WebSocket protocol itself (tungstenite, loopback only): it offers the
//! `foxglove.sdk.v1` subprotocol, reads `serverInfo` and `advertise`, subscribes to every
//! channel and parses the binary message frames (opcode 0x01, u32 subscription id, u64
//! log time in ns, JSON payload).
//!
//! Each test takes the machine-wide lock of the multi-process tests (via `Run`), uses its
//! own prefix and a free port (`--bind 127.0.0.1:0`), ends only the processes it started,
//! and bounds every wait.

use exo_shared::params::ControllerKind;
use exo_tests::{PLANT_RT, Run, STAGE_RT, scenario, wait_until};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::net::TcpStream;
use std::sync::mpsc;
use std::time::{Duration, Instant};
use tungstenite::client::IntoClientRequest;
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

const MONITOR_RT: [&str; 2] = ["--cpu", "0"];

/// The 1 kHz channels, thinned to `--rate`.
const DECIMATED: [&str; 4] = ["/exo/truth", "/exo/state", "/exo/estimate", "/exo/command"];
const HEALTH: [&str; 3] = ["/exo/health/plant", "/exo/health/observer", "/exo/health/controller"];
const LOG: &str = "/exo/log";

fn all_topics() -> Vec<&'static str> {
    DECIMATED.iter().chain(&HEALTH).chain([&LOG]).copied().collect()
}

fn u(v: &Value) -> u64 {
    v.as_u64().unwrap_or_else(|| panic!("not a count: {v}"))
}

/// One message frame as received: its log time and what the test needs of its payload.
#[derive(Debug, Clone)]
struct Frame {
    log_time: u64,
    seq: Option<u64>,
    t_sim_s: Option<f64>,
}

/// What the client saw.
#[derive(Debug, Default)]
struct Seen {
    subprotocol: String,
    server_info: Value,
    /// topic → its channel advertisement.
    advertised: BTreeMap<String, Value>,
    /// topic → frames, in arrival order.
    frames: BTreeMap<String, Vec<Frame>>,
    /// topic → the first payload (the fields checked).
    first: BTreeMap<String, Value>,
    /// Every `/exo/log` payload.
    logs: Vec<(u64, Value)>,
    /// Status messages (the server's answers to what it refuses).
    statuses: Vec<Value>,
    /// Payloads whose keys are not their schema's properties.
    schema_mismatches: Vec<String>,
    closed_by_server: bool,
}

fn connect(url: &str) -> (WebSocket<TcpStream>, String) {
    let mut req = url.into_client_request().expect("a ws:// URL");
    req.headers_mut().insert("Sec-WebSocket-Protocol", HeaderValue::from_static("foxglove.sdk.v1"));
    let addr = url.trim_start_matches("ws://");
    let stream = TcpStream::connect(addr).unwrap_or_else(|e| panic!("connecting to {addr}: {e}"));
    let (ws, resp) = tungstenite::client(req, stream).expect("the WebSocket handshake");
    let proto =
        resp.headers().get("Sec-WebSocket-Protocol").and_then(|h| h.to_str().ok()).unwrap_or_default().to_owned();
    // A bounded read, so that the client also stops by its own deadline.
    ws.get_ref().set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    (ws, proto)
}

fn schema_keys(channel: &Value) -> Vec<String> {
    let schema: Value = serde_json::from_str(channel["schema"].as_str().unwrap_or("{}")).unwrap_or_default();
    schema["properties"].as_object().map(|p| p.keys().cloned().collect()).unwrap_or_default()
}

/// Connects to `url`, subscribes to every advertised channel once all of ours are
/// advertised (then says so on `ready`), optionally tries what a viewer must not be able
/// to do (publish, parameters, services), and collects frames until the server closes
/// the connection or `deadline`.
fn watch(url: String, ready: mpsc::Sender<()>, deadline: Instant, misbehave: bool) -> Seen {
    let (mut ws, subprotocol) = connect(&url);
    let mut seen = Seen { subprotocol, ..Seen::default() };
    let mut subs: BTreeMap<u32, String> = BTreeMap::new();
    let mut keys: BTreeMap<String, Vec<String>> = BTreeMap::new();
    while Instant::now() < deadline {
        let msg = match ws.read() {
            Ok(m) => m,
            Err(tungstenite::Error::Io(e))
                if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) =>
            {
                continue;
            }
            Err(_) => {
                seen.closed_by_server = true;
                break;
            }
        };
        match msg {
            Message::Text(t) => {
                let v: Value = serde_json::from_str(t.as_str()).expect("a JSON control message");
                match v["op"].as_str() {
                    Some("serverInfo") => seen.server_info = v,
                    Some("advertise") => {
                        for c in v["channels"].as_array().into_iter().flatten() {
                            let topic = c["topic"].as_str().unwrap().to_owned();
                            keys.insert(topic.clone(), schema_keys(c));
                            seen.advertised.insert(topic, c.clone());
                        }
                        if subs.is_empty() && all_topics().iter().all(|t| seen.advertised.contains_key(*t)) {
                            let mut list = Vec::new();
                            for (i, (topic, c)) in seen.advertised.iter().enumerate() {
                                subs.insert(i as u32 + 1, topic.clone());
                                list.push(json!({"id": i + 1, "channelId": c["id"]}));
                            }
                            let sub = json!({"op": "subscribe", "subscriptions": list});
                            ws.send(Message::text(sub.to_string())).unwrap();
                            if misbehave {
                                try_to_command(&mut ws);
                            }
                            let _ = ready.send(());
                        }
                    }
                    Some("status") => seen.statuses.push(v),
                    _ => {}
                }
            }
            Message::Binary(b) => {
                assert!(b.len() >= 13, "a message frame of {} bytes", b.len());
                assert_eq!(b[0], 0x01, "opcode of a message frame");
                let sub = u32::from_le_bytes(b[1..5].try_into().unwrap());
                let log_time = u64::from_le_bytes(b[5..13].try_into().unwrap());
                let topic = subs.get(&sub).unwrap_or_else(|| panic!("frame for unknown subscription {sub}")).clone();
                let v: Value = serde_json::from_slice(&b[13..]).expect("a JSON payload");
                let mut got: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
                got.sort();
                let mut want = keys.get(&topic).cloned().unwrap_or_default();
                want.sort();
                if topic != LOG && got != want && seen.schema_mismatches.len() < 5 {
                    seen.schema_mismatches.push(format!("{topic}: {got:?} vs schema {want:?}"));
                }
                seen.first.entry(topic.clone()).or_insert_with(|| v.clone());
                if topic == LOG {
                    seen.logs.push((log_time, v.clone()));
                }
                seen.frames.entry(topic).or_default().push(Frame {
                    log_time,
                    seq: v["seq"].as_u64(),
                    t_sim_s: v["t_sim_s"].as_f64().or_else(|| v["t_s"].as_f64()),
                });
            }
            Message::Close(_) => {
                seen.closed_by_server = true;
                break;
            }
            _ => {}
        }
    }
    seen
}

/// What a remote viewer must not be able to do: advertise a channel to publish on (say,
/// a command), publish into it, read or set parameters, call a service.
fn try_to_command(ws: &mut WebSocket<TcpStream>) {
    let adv = json!({"op": "advertise", "channels": [
        {"id": 1, "topic": "/exo/command", "encoding": "json", "schemaName": "exo_aan.TorqueCommand"}]});
    ws.send(Message::text(adv.to_string())).unwrap();
    let mut frame = vec![0x01u8];
    frame.extend_from_slice(&1u32.to_le_bytes());
    frame.extend_from_slice(br#"{"tau_con_hip": 100.0, "tau_con_knee": 100.0}"#);
    ws.send(Message::binary(frame)).unwrap();
    let get = json!({"op": "getParameters", "parameterNames": [], "id": "p"});
    ws.send(Message::text(get.to_string())).unwrap();
    let set = json!({"op": "setParameters", "parameters": [{"name": "rate", "value": 1}], "id": "s"});
    ws.send(Message::text(set.to_string())).unwrap();
    let mut call = vec![0x02u8];
    call.extend_from_slice(&1u32.to_le_bytes());
    call.extend_from_slice(&1u32.to_le_bytes());
    call.extend_from_slice(&4u32.to_le_bytes());
    call.extend_from_slice(b"json{}");
    ws.send(Message::binary(call)).unwrap();
}

/// Waits for the monitor's start-up line and returns the URL it serves on.
fn served_url(run: &Run, name: &str) -> String {
    let log = run.dir.join(format!("{name}.log"));
    let mut url = None;
    let ok = wait_until(Duration::from_secs(20), || {
        let text = std::fs::read_to_string(&log).unwrap_or_default();
        url = text.split_whitespace().find(|w| w.starts_with("ws://127.0.0.1:")).map(str::to_owned);
        url.is_some()
    });
    assert!(ok, "{name} did not say where it serves\n{}", run.logs());
    url.unwrap()
}

/// Waits until the monitor's JSON line says the truth service is open.
fn wait_attached(run: &Run, name: &str) {
    let log = run.dir.join(format!("{name}.log"));
    let ok = wait_until(Duration::from_secs(20), || {
        std::fs::read_to_string(&log).is_ok_and(|t| t.contains("\"truth\":true"))
    });
    assert!(ok, "{name} did not attach\n{}", run.logs());
}

fn start_stages(run: &mut Run, sp: &str) {
    let stage = [&["--scenario", sp, "--log", "warn"][..], &STAGE_RT[..]].concat();
    run.start("exo-observer", "observer", &stage);
    run.start("exo-controller", "controller", &stage);
}

fn start_plant(run: &mut Run, sp: &str) {
    let plant = [&["--scenario", sp, "--log", "warn"][..], &PLANT_RT[..]].concat();
    run.start("exo-plant", "plant", &plant);
}

/// One real-time run of `duration_s` with the bridge at `rate` (None: no bridge) and a
/// client subscribed to everything from before the first cycle; `during` acts on the
/// run while it goes. Returns the plant's summary, the monitor's and what the client saw.
fn run_with_bridge(
    name: &str,
    duration_s: f64,
    rate: Option<u32>,
    misbehave: bool,
    during: impl FnOnce(&mut Run),
) -> (Value, Option<(Value, Seen)>) {
    let s = scenario(ControllerKind::Apc, 0.7, duration_s);
    let mut run = Run::new(name);
    let sp = run.scenario_file(&s);
    let sp = sp.to_str().unwrap().to_owned();
    let mut client = None;
    if let Some(rate) = rate {
        // The bridge first: it waits for a pipeline that has not started yet.
        let rate = rate.to_string();
        let args =
            [&["foxglove", "--bind", "127.0.0.1:0", "--rate", &rate, "--until-plant-stops"][..], &MONITOR_RT[..]]
                .concat();
        run.start("exo-monitor", "monitor", &args);
        let url = served_url(&run, "monitor");
        let (tx, rx) = mpsc::channel();
        let deadline = Instant::now() + Duration::from_secs_f64(duration_s + 90.0);
        client = Some(std::thread::spawn(move || watch(url, tx, deadline, misbehave)));
        assert!(rx.recv_timeout(Duration::from_secs(20)).is_ok(), "the client did not subscribe\n{}", run.logs());
        // The plant next (it waits for its peers): the bridge attaches before cycle 0.
        start_plant(&mut run, &sp);
        wait_attached(&run, "monitor");
        start_stages(&mut run, &sp);
    } else {
        start_stages(&mut run, &sp);
        start_plant(&mut run, &sp);
    }
    during(&mut run);
    run.finish_pipeline(Duration::from_secs_f64(duration_s + 60.0));
    let plant = run.summary("plant");
    let Some(client) = client else { return (plant, None) };
    // --until-plant-stops: the monitor ends by itself after the plant's last samples,
    // stopping its server, which closes the client's connection.
    let st = run.proc("monitor").wait_timeout(Duration::from_secs(30));
    assert_eq!(st.and_then(|s| s.code()), Some(0), "monitor\n{}", run.logs());
    let seen = client.join().expect("the client thread");
    let mon = run.summary("monitor");
    (plant, Some((mon, seen)))
}

/// Frames of `topic` per simulated second (by their log time).
fn per_second(seen: &Seen, topic: &str) -> BTreeMap<u64, u64> {
    let mut n = BTreeMap::new();
    for f in seen.frames.get(topic).into_iter().flatten() {
        *n.entry(f.log_time / 1_000_000_000).or_insert(0) += 1;
    }
    n
}

/// The monitor's own account of the stream behind a decimated topic: samples it lost
/// (gaps in `seq`, also a stage skipping an input).
fn stream_lost(mon: &Value, topic: &str) -> u64 {
    match topic {
        "/exo/truth" => u(&mon["samples"]["lost"]),
        "/exo/state" => u(&mon["processes"]["plant"]["stream"]["lost"]),
        "/exo/estimate" => u(&mon["processes"]["observer"]["stream"]["lost"]),
        _ => u(&mon["processes"]["controller"]["stream"]["lost"]),
    }
}

/// Checks the counts of the decimated channels: `rate` frames in each simulated second
/// of the run (the truth stream exactly; a stage's stream short by at most what the
/// monitor saw missing from it), each frame's log time = its sample's simulated time,
/// seq increasing, and the client got every frame the bridge says it sent.
///
/// The truth service exists before cycle 0 (the plant creates it, then waits for its
/// peers), so the bridge reads it from cycle 0. The estimate and command services appear
/// with the observer and the controller, which start the loop at once; the monitor
/// opens a service within 200 ms of its appearing, so their first simulated second is
/// not counted.
fn check_counts(seen: &Seen, mon: &Value, rate: u64, seconds: u64) {
    for topic in DECIMATED {
        let n = per_second(seen, topic);
        let lost = stream_lost(mon, topic);
        eprintln!(
            "{topic}: per simulated second {:?} (rate {rate}; the monitor saw {lost} lost)",
            n.values().collect::<Vec<_>>()
        );
        let mut short = 0;
        let from = if topic == "/exo/truth" { 0 } else { 1 };
        for s in from..seconds {
            let got = n.get(&s).copied().unwrap_or(0);
            assert!(got <= rate, "{topic}: {got} frames in simulated second {s} at --rate {rate}");
            short += rate - got;
        }
        assert!(n.keys().all(|s| *s < seconds), "{topic}: frames after the run: {n:?}");
        if topic == "/exo/truth" {
            assert_eq!(lost, 0, "{mon}");
            assert_eq!(short, 0, "{topic}: {n:?}");
        } else {
            assert!(
                short <= lost,
                "{topic}: {short} frames short of {rate}/s, the monitor saw only {lost} lost: {n:?}"
            );
        }
        let frames = &seen.frames[topic];
        let mut last = None;
        for f in frames {
            let t = f.t_sim_s.unwrap_or_else(|| panic!("{topic}: no simulated time"));
            assert_eq!(f.log_time, (t * 1e9).round() as u64, "{topic}: log time is not the simulated time");
            assert!(last < f.seq, "{topic}: seq {:?} after {last:?}", f.seq);
            last = f.seq;
        }
        assert_eq!(frames.len() as u64, u(&mon["foxglove"]["messages"][topic]), "{topic}: sent vs received");
    }
}

/// The bridge at its default rate, started before the pipeline, with a client that also
/// tries to publish, to use parameters and to call a service: every channel arrives
/// with its fields and units, 100 messages per simulated second on the 1 kHz channels,
/// every heartbeat of every process, the plant's arming as a log message — and the
/// server refuses everything but subscriptions.
#[test]
fn every_channel_arrives_at_its_rate_and_the_viewer_cannot_command() {
    let seconds = 5;
    let (plant, got) = run_with_bridge("fox-channels", seconds as f64, Some(100), true, |_| {});
    let (mon, seen) = got.unwrap();
    eprintln!("monitor: {}", mon["foxglove"]);
    assert_eq!(seen.subprotocol, "foxglove.sdk.v1");
    assert!(seen.closed_by_server, "the server did not close the connection when the monitor ended");
    assert!(seen.schema_mismatches.is_empty(), "{:?}", seen.schema_mismatches);

    // serverInfo: no capability at all — nothing but subscriptions is taken.
    let info = &seen.server_info;
    assert_eq!(info["op"], "serverInfo");
    assert_eq!(info["capabilities"], json!([]), "{info}");
    assert!(info["name"].as_str().unwrap().contains("fox-channels"), "{info}");
    // Every refused request was answered with an error status (advertise, parameters),
    // and the command the client "published" never reached the loop: the plant applied
    // nothing beyond the command range (it would have counted command_invalid).
    let errors: Vec<&str> =
        seen.statuses.iter().filter(|s| s["level"] == 2).filter_map(|s| s["message"].as_str()).collect();
    eprintln!("refusals: {errors:?}");
    assert!(errors.iter().any(|m| m.contains("clientPublish")), "{errors:?}");
    assert!(errors.iter().any(|m| m.contains("arameters")), "{errors:?}");
    assert_eq!(u(&plant["misses"]["command_invalid"]), 0, "{plant}");

    // Channels: encodings, schemas, units in the titles.
    for topic in all_topics() {
        let c = &seen.advertised[topic];
        assert_eq!(c["encoding"], "json", "{topic}");
        assert_eq!(c["schemaEncoding"], "jsonschema", "{topic}");
        assert!(seen.frames.get(topic).is_some_and(|f| !f.is_empty()), "no frame on {topic}");
    }
    assert_eq!(seen.advertised[LOG]["schemaName"], "foxglove.Log");
    let title = |topic: &str, field: &str| {
        let schema: Value = serde_json::from_str(seen.advertised[topic]["schema"].as_str().unwrap()).unwrap();
        schema["properties"][field]["title"].as_str().unwrap_or_default().to_owned()
    };
    assert_eq!(title("/exo/truth", "q_e_knee"), "true exoskeleton angle q_e, knee [rad]");
    assert_eq!(title("/exo/truth", "tau_jhd_hip"), "desired interaction torque τ_Jhd, hip [N·m]");
    assert_eq!(title("/exo/state", "dq_h_hip"), "measured human velocity q̇_h, hip [rad/s]");
    assert_eq!(title("/exo/estimate", "t_o_knee"), "HTMO estimate T_o of the wearer's torque, knee [N·m]");
    assert_eq!(title("/exo/command", "tau_con_hip"), "motor torque command τ_con, hip [N·m]");

    // The paper's quantities, per joint.
    let first = |topic: &str| &seen.first[topic];
    for j in ["hip", "knee"] {
        for f in ["q_d", "q_h", "q_e", "q_ed", "tau_h", "tau_hat", "tau_jh", "tau_jhd", "tau_con"] {
            assert!(first("/exo/truth")[format!("{f}_{j}")].is_f64(), "truth {f}_{j}");
        }
        for f in ["q_h", "dq_h", "q_e", "dq_e"] {
            assert!(first("/exo/state")[format!("{f}_{j}")].is_f64(), "state {f}_{j}");
        }
        assert!(first("/exo/estimate")[format!("t_o_{j}")].is_f64(), "estimate t_o_{j}");
        for f in ["tau_con", "u", "q_ed", "tau_jhd", "tau_crt", "t_o"] {
            assert!(first("/exo/command")[format!("{f}_{j}")].is_f64(), "command {f}_{j}");
        }
    }
    for topic in HEALTH {
        let h = first(topic);
        assert!(h["misses"]["command_late"].is_u64() && h["misses"]["budget_overrun"].is_u64(), "{topic}: {h}");
        assert!(h["compute_ns"]["p99"].is_u64() && h["mode_cycles"]["safe"].is_u64(), "{topic}: {h}");
        assert!(h["state"].is_string(), "{topic}: {h}");
    }

    // Counts: 100 per simulated second on the 1 kHz channels.
    check_counts(&seen, &mon, 100, seconds);
    // Heartbeats: all of them (10 Hz per process, never thinned), each at its process's
    // simulated time.
    for topic in HEALTH {
        let frames = &seen.frames[topic];
        assert_eq!(frames.len() as u64, u(&mon["foxglove"]["messages"][topic]), "{topic}");
        assert!(frames.len() as u64 >= 8 * seconds, "{topic}: {} heartbeats in {seconds} s", frames.len());
        for f in frames {
            let t = f.t_sim_s.unwrap_or(0.0);
            assert_eq!(f.log_time, (t * 1e9).round() as u64, "{topic}");
        }
    }
    // Log: the monitor attached at cycle 0, each process came up; each entry a
    // foxglove.Log whose timestamp is its log time.
    let messages: Vec<String> =
        seen.logs.iter().map(|(_, v)| format!("{} {}", v["name"], v["message"].as_str().unwrap())).collect();
    eprintln!("log: {messages:#?}");
    assert_eq!(seen.logs.len() as u64, u(&mon["foxglove"]["messages"][LOG]));
    for (t, v) in &seen.logs {
        let ts = &v["timestamp"];
        assert_eq!(u(&ts["sec"]) * 1_000_000_000 + u(&ts["nsec"]), *t, "{v}");
        assert!((1..=5).contains(&u(&v["level"])), "{v}");
    }
    assert!(messages.iter().any(|m| m.starts_with("\"plant\" attached at k = 0 (t = 0.000 s)")), "{messages:?}");
    for p in ["plant", "observer", "controller"] {
        assert!(messages.iter().any(|m| m.starts_with(&format!("\"{p}\" {p} (pid"))), "{p}: {messages:?}");
    }
}

/// Safe mode and re-arming arrive as log messages at their cycle: the controller is
/// frozen (SIGSTOP) for 150 ms in a real-time run — the plant holds, goes to safe mode,
/// and re-arms once the controller's commands flow again.
#[test]
fn safe_mode_and_rearming_arrive_as_log_messages() {
    let (plant, got) = run_with_bridge("fox-modes", 4.0, Some(100), false, |run| {
        std::thread::sleep(Duration::from_millis(1500));
        run.proc("controller").signal(libc::SIGSTOP);
        std::thread::sleep(Duration::from_millis(150));
        run.proc("controller").signal(libc::SIGCONT);
    });
    let (_mon, seen) = got.unwrap();
    let entries: Vec<(u64, u64, String)> = seen
        .logs
        .iter()
        .filter(|(_, v)| v["name"] == "plant")
        .map(|(t, v)| (*t, u(&v["level"]), v["message"].as_str().unwrap().to_owned()))
        .collect();
    eprintln!(
        "plant log: {entries:#?}\nplant: safe_mode_entries {} rearms {}",
        plant["safe_mode_entries"], plant["rearms"]
    );
    assert!(u(&plant["safe_mode_entries"]) >= 1 && u(&plant["rearms"]) >= 1, "{plant}");
    let safe: Vec<&(u64, u64, String)> = entries.iter().filter(|e| e.2.starts_with("safe mode at")).collect();
    let rearm: Vec<&(u64, u64, String)> = entries.iter().filter(|e| e.2.starts_with("re-armed at")).collect();
    assert_eq!(safe.len() as u64, u(&plant["safe_mode_entries"]), "{entries:?}");
    assert_eq!(rearm.len() as u64, u(&plant["rearms"]), "{entries:?}");
    // WARNING for safe mode, INFO for re-arming; re-armed after safe mode, at least
    // rearm_after_cycles (100) later, both after the freeze began (≈ 1.5 s in).
    assert_eq!((safe[0].1, rearm[0].1), (3, 2));
    assert!(safe[0].0 >= 500_000_000 && rearm[0].0 >= safe[0].0 + 100_000_000, "{entries:?}");
}

/// The loop with the bridge at its full rate (1000 Hz, a client subscribed to every
/// channel) against a run without it, measured in the same test: misses and
/// sense→actuate p99 are reported (a time is not asserted: host noise), the counts are
/// checked (every sample of every 1 kHz channel).
#[test]
fn the_loop_with_the_bridge_at_1_khz_against_without() {
    let seconds = 10;
    let (base, _) = run_with_bridge("fox-detached", seconds as f64, None, false, |_| {});
    let (with, got) = run_with_bridge("fox-attached", seconds as f64, Some(1000), false, |_| {});
    let (mon, seen) = got.unwrap();
    let p99 = |p: &Value| u(&p["sense_to_actuate_ns"]["p99"]);
    let p999 = |p: &Value| u(&p["sense_to_actuate_ns"]["p999"]);
    eprintln!(
        "without bridge: misses {} safe-mode entries {} sense→actuate p99 {} µs p99.9 {} µs\n   with bridge (1 kHz, one client): misses {} safe-mode entries {} sense→actuate p99 {} µs p99.9 {} µs",
        base["misses"],
        base["safe_mode_entries"],
        p99(&base) as f64 / 1e3,
        p999(&base) as f64 / 1e3,
        with["misses"],
        with["safe_mode_entries"],
        p99(&with) as f64 / 1e3,
        p999(&with) as f64 / 1e3,
    );
    eprintln!("bridge: {}", mon["foxglove"]);
    for p in [&base, &with] {
        assert_eq!(u(&p["published"]), seconds * 1000);
        assert_eq!(u(&p["accounted"]), seconds * 1000, "{p}");
    }
    check_counts(&seen, &mon, 1000, seconds);
}
