//! The stage samples' JSON messages and their JSON Schemas (units in the titles).

use super::*;

/// How a field is read from a sample.
enum Get<T> {
    /// An integer.
    Int(fn(&T) -> u64),
    /// A number (a non-finite one is written `null`).
    Num(fn(&T) -> f64),
    /// A number per joint: `<name>_hip`, `<name>_knee`.
    Joints(fn(&T) -> [f64; 2]),
}

/// One field of a message: its name, its title (with the unit) and how it is read.
struct Field<T> {
    name: &'static str,
    title: &'static str,
    get: Get<T>,
}

const fn int<T>(name: &'static str, title: &'static str, get: fn(&T) -> u64) -> Field<T> {
    Field { name, title, get: Get::Int(get) }
}

const fn num<T>(name: &'static str, title: &'static str, get: fn(&T) -> f64) -> Field<T> {
    Field { name, title, get: Get::Num(get) }
}

const fn joints<T>(name: &'static str, title: &'static str, get: fn(&T) -> [f64; 2]) -> Field<T> {
    Field { name, title, get: Get::Joints(get) }
}

const JOINTS: [&str; 2] = ["hip", "knee"];

const STATE_FIELDS: &[Field<JointState>] = &[
    int("seq", "sample index k", |s| s.seq),
    num("t_sim_s", "simulated time t = k·Δt [s]", |s| s.t_sim_s),
    int("stamp_ns", "CLOCK_MONOTONIC at publication [ns]", |s| s.stamp_ns),
    joints("q_h", "measured human angle q_h [rad]", |s| s.q_h_rad),
    joints("dq_h", "measured human velocity q̇_h [rad/s]", |s| s.dq_h_rad_s),
    joints("q_e", "measured exoskeleton angle q_e [rad]", |s| s.q_e_rad),
    joints("dq_e", "measured exoskeleton velocity q̇_e [rad/s]", |s| s.dq_e_rad_s),
    int("plant_mode", "what the plant did with the previous command: 0 tracking, 1 hold, 2 safe, 3 disarmed", |s| {
        u64::from(s.plant_mode)
    }),
];

const ESTIMATE_FIELDS: &[Field<TorqueEstimate>] = &[
    int("seq", "sample index k", |e| e.seq),
    num("t_sim_s", "simulated time t = k·Δt [s]", |e| e.t_sim_s),
    int("stamp_ns", "CLOCK_MONOTONIC at publication [ns]", |e| e.stamp_ns),
    int("state_seq", "seq of the joint state it answers", |e| e.state_seq),
    joints("t_o", "HTMO estimate T_o of the wearer's torque [N·m]", |e| e.t_o_nm),
    int("compute_ns", "the observer's compute time for this sample [ns]", |e| e.compute_ns),
    int("samples_since_start", "samples since the observer (re)started", |e| e.samples_since_start),
];

const COMMAND_FIELDS: &[Field<TorqueCommand>] = &[
    int("seq", "sample index k", |c| c.seq),
    num("t_sim_s", "simulated time t = k·Δt [s]", |c| c.t_sim_s),
    int("stamp_ns", "CLOCK_MONOTONIC at publication [ns]", |c| c.stamp_ns),
    int("state_seq", "seq of the joint state it answers", |c| c.state_seq),
    joints("tau_con", "motor torque command τ_con [N·m]", |c| c.tau_con_nm),
    joints("u", "tracking law output u [N·m]", |c| c.u_nm),
    joints("q_ed", "target exoskeleton trajectory q_ed [rad]", |c| c.q_ed_rad),
    joints("dq_ed", "target velocity q̇_ed [rad/s]", |c| c.dq_ed_rad_s),
    joints("ddq_ed", "target acceleration q̈_ed [rad/s²]", |c| c.ddq_ed_rad_s2),
    joints("tau_jhd", "desired interaction torque τ_Jhd [N·m]", |c| c.tau_jhd_nm),
    joints("tau_crt", "required torque τ_crt, nominal model [N·m]", |c| c.tau_crt_nm),
    joints("t_o", "HTMO estimate T_o used [N·m]", |c| c.t_o_nm),
    int("compute_ns", "the controller's compute time for this sample [ns]", |c| c.compute_ns),
    int("controller", "controller law code", |c| u64::from(c.controller)),
    int("mode", "0 tracking, 1 settling (a just-started stage)", |c| u64::from(c.mode)),
];

fn key(buf: &mut Vec<u8>, first: &mut bool, name: &str, joint: Option<&str>) {
    buf.extend_from_slice(if *first { b"{\"" } else { b",\"" });
    *first = false;
    buf.extend_from_slice(name.as_bytes());
    if let Some(j) = joint {
        buf.push(b'_');
        buf.extend_from_slice(j.as_bytes());
    }
    buf.extend_from_slice(b"\":");
}

/// The flat JSON object of a sample's `fields`.
fn message<T>(buf: &mut Vec<u8>, fields: &[Field<T>], x: &T) {
    buf.clear();
    let mut first = true;
    for f in fields {
        match f.get {
            Get::Int(g) => {
                key(buf, &mut first, f.name, None);
                push_u64(buf, g(x));
            }
            Get::Num(g) => {
                key(buf, &mut first, f.name, None);
                push_f64(buf, g(x));
            }
            Get::Joints(g) => {
                for (j, v) in JOINTS.iter().zip(g(x)) {
                    key(buf, &mut first, f.name, Some(j));
                    push_f64(buf, v);
                }
            }
        }
    }
    buf.push(b'}');
}

/// The JSON Schema of a message of `fields`; a joint's title is the field's with the
/// joint named before the unit ("measured human angle q_h, knee [rad]").
fn schema<T>(title: &str, description: &str, fields: &[Field<T>]) -> Value {
    let mut props = serde_json::Map::new();
    for f in fields {
        match f.get {
            Get::Int(_) => {
                props.insert(f.name.into(), json!({"type": "integer", "title": f.title}));
            }
            Get::Num(_) => {
                props.insert(f.name.into(), json!({"type": ["number", "null"], "title": f.title}));
            }
            Get::Joints(_) => {
                for j in JOINTS {
                    let t = match f.title.rsplit_once(" [") {
                        Some((what, unit)) => format!("{what}, {j} [{unit}"),
                        None => format!("{}, {j}", f.title),
                    };
                    props.insert(format!("{}_{j}", f.name), json!({"type": ["number", "null"], "title": t}));
                }
            }
        }
    }
    let required: Vec<&String> = props.keys().collect();
    json!({"title": title, "description": description, "type": "object", "properties": props, "required": required})
}

/// The JSON Schema of `/exo/state` messages.
pub fn state_schema() -> Value {
    schema("exo_aan.JointState", "The plant's measured joint state of one sample (what the stages see)", STATE_FIELDS)
}

/// The JSON Schema of `/exo/estimate` messages.
pub fn estimate_schema() -> Value {
    schema("exo_aan.TorqueEstimate", "The observer's estimate of the wearer's torque for one sample", ESTIMATE_FIELDS)
}

/// The JSON Schema of `/exo/command` messages.
pub fn command_schema() -> Value {
    schema(
        "exo_aan.TorqueCommand",
        "The controller's command for one sample, with its intermediate terms",
        COMMAND_FIELDS,
    )
}

/// The JSON message of a joint state.
pub fn state_message(buf: &mut Vec<u8>, s: &JointState) {
    message(buf, STATE_FIELDS, s);
}

/// The JSON message of an estimate.
pub fn estimate_message(buf: &mut Vec<u8>, e: &TorqueEstimate) {
    message(buf, ESTIMATE_FIELDS, e);
}

/// The JSON message of a command.
pub fn command_message(buf: &mut Vec<u8>, c: &TorqueCommand) {
    message(buf, COMMAND_FIELDS, c);
}
