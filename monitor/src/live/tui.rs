//! The live terminal view (ratatui on crossterm). Drawing is a pure function of a
//! [`MonitorState`] and the view's own [`Ui`] state ([`render`]), so a test renders a
//! fixed state into ratatui's `TestBackend` and reads the cells.
//!
//! Views (Tab / Shift-Tab or 1–3): **overview** (process table, the eight charts, tracking
//! RMS), **charts** (the charts alone, larger), **latency** (every percentile the monitor
//! has, per process and window, and the stream counters). `p` or space freezes the
//! display (the monitor keeps reading and counting meanwhile); `q`, Esc or Ctrl-C quits.

use crate::live::json::plant_mode_name;
use crate::live::state::{CHART_SPAN_S, ChartKind, LATENCY_WINDOW_S, Liveness, MonitorState, RMS_FROM_S};
use exo_shared::wire::{LatencySummary, MissKind, ProcessKind};
use ratatui::Frame;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::symbols::Marker;
use ratatui::text::{Line, Span};
use ratatui::widgets::{Axis, Block, Borders, Cell, Chart, Dataset, GraphType, Paragraph, Row, Table};

/// Which screen is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum View {
    /// Process table, charts, RMS.
    #[default]
    Overview,
    /// Charts only.
    Charts,
    /// Latency percentiles and stream counters.
    Latency,
}

impl View {
    const ALL: [View; 3] = [Self::Overview, Self::Charts, Self::Latency];

    fn name(self) -> &'static str {
        match self {
            Self::Overview => "overview",
            Self::Charts => "charts",
            Self::Latency => "latency",
        }
    }

    fn index(self) -> usize {
        Self::ALL.iter().position(|v| *v == self).unwrap_or(0)
    }
}

/// The view's own state.
#[derive(Debug, Clone, Default)]
pub struct Ui {
    /// The screen shown.
    pub view: View,
    /// While paused: the state frozen at the moment of pausing.
    pub paused: Option<Box<MonitorState>>,
}

/// What a key asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Nothing for the caller (the view may have changed).
    None,
    /// Leave.
    Quit,
}

/// Handles one key (`live`: the current state, frozen when pausing).
pub fn on_key(ui: &mut Ui, key: KeyEvent, live: &MonitorState) -> Action {
    if key.kind != KeyEventKind::Press {
        return Action::None;
    }
    match key.code {
        KeyCode::Char('q') | KeyCode::Esc => return Action::Quit,
        KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => return Action::Quit,
        KeyCode::Char('p') | KeyCode::Char(' ') => {
            ui.paused = match ui.paused.take() {
                Some(_) => None,
                None => Some(Box::new(live.clone())),
            };
        }
        KeyCode::Tab => ui.view = View::ALL[(ui.view.index() + 1) % View::ALL.len()],
        KeyCode::BackTab => ui.view = View::ALL[(ui.view.index() + View::ALL.len() - 1) % View::ALL.len()],
        KeyCode::Char('1') => ui.view = View::Overview,
        KeyCode::Char('2') => ui.view = View::Charts,
        KeyCode::Char('3') => ui.view = View::Latency,
        _ => {}
    }
    Action::None
}

/// The colour of a process state.
pub fn liveness_style(l: Liveness) -> Style {
    match l {
        Liveness::Running => Style::new().fg(Color::Green),
        Liveness::Safe => Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD),
        Liveness::Stalled => Style::new().fg(Color::LightRed).add_modifier(Modifier::BOLD),
        Liveness::Dead => Style::new().fg(Color::Red).add_modifier(Modifier::BOLD | Modifier::REVERSED),
        Liveness::Stopping | Liveness::Stopped => Style::new().fg(Color::DarkGray),
        Liveness::Absent | Liveness::Starting | Liveness::Ready => Style::new().fg(Color::Blue),
    }
}

fn us(ns: u64) -> String {
    format!("{:.1}", ns as f64 / 1000.0)
}

fn triple(s: &LatencySummary) -> String {
    if s.count == 0 { "—".into() } else { format!("{}/{}/{}", us(s.p50_ns), us(s.p99_ns), us(s.max_ns)) }
}

/// Draws the whole screen.
pub fn render(frame: &mut Frame, live: &MonitorState, ui: &Ui) {
    let st = ui.paused.as_deref().unwrap_or(live);
    let [header, body, footer] =
        Layout::vertical([Constraint::Length(2), Constraint::Min(0), Constraint::Length(1)]).areas(frame.area());
    frame.render_widget(header_widget(st, ui), header);
    match ui.view {
        View::Overview => {
            let [table, charts, rms] =
                Layout::vertical([Constraint::Length(6), Constraint::Min(0), Constraint::Length(1)]).areas(body);
            frame.render_widget(process_table(st), table);
            render_charts(frame, st, charts);
            frame.render_widget(rms_line(st), rms);
        }
        View::Charts => {
            let [charts, rms] = Layout::vertical([Constraint::Min(0), Constraint::Length(1)]).areas(body);
            render_charts(frame, st, charts);
            frame.render_widget(rms_line(st), rms);
        }
        View::Latency => {
            let [table, streams] = Layout::vertical([Constraint::Min(0), Constraint::Length(5)]).areas(body);
            frame.render_widget(latency_table(st), table);
            frame.render_widget(streams_widget(st), streams);
        }
    }
    frame.render_widget(footer_widget(ui), footer);
}

fn header_widget<'a>(st: &MonitorState, ui: &Ui) -> Paragraph<'a> {
    let mut first = vec![
        Span::styled("exo-monitor", Style::new().add_modifier(Modifier::BOLD)),
        Span::raw(format!("  prefix {}", st.prefix)),
        Span::raw(match st.t_sim_s() {
            Some(t) => format!("  t_sim {t:.3} s"),
            None => "  t_sim —".into(),
        }),
        Span::raw(format!("  plant mode {}", st.plant_mode().map_or("—", plant_mode_name))),
        Span::raw(format!("  samples {} received, ", st.truth.received)),
        Span::styled(
            format!("{} lost", st.truth.lost),
            if st.truth.lost > 0 { Style::new().fg(Color::Red).add_modifier(Modifier::BOLD) } else { Style::new() },
        ),
    ];
    if ui.paused.is_some() {
        first.push(Span::styled("  [PAUSED]", Style::new().fg(Color::Black).bg(Color::Yellow)));
    }
    let a = st.attached;
    let second = if !a.health && !a.truth {
        Line::styled(
            format!("waiting for the pipeline `{}` (its services do not exist yet)", st.prefix),
            Style::new().fg(Color::Yellow),
        )
    } else {
        let mark = |name: &str, on: bool| {
            Span::styled(
                format!("{name} {} ", if on { "✓" } else { "·" }),
                Style::new().fg(if on { Color::Green } else { Color::DarkGray }),
            )
        };
        let mut v = vec![
            Span::raw("attached: "),
            mark("state", a.state),
            mark("estimate", a.estimate),
            mark("command", a.command),
            mark("truth", a.truth),
            mark("health", a.health),
        ];
        if let Some(e) = &st.last_error {
            v.push(Span::styled(format!(" last error: {e}"), Style::new().fg(Color::Red)));
        }
        Line::from(v)
    };
    Paragraph::new(vec![Line::from(first), second])
}

const MISS_HEADERS: [&str; 6] = ["late", "missing", "invalid", "stale", "overrun", "late start"];

fn process_table<'a>(st: &MonitorState) -> Table<'a> {
    let now = st.now_ns;
    let mut header = vec!["process", "state", "pid", "rate Hz", "cycles"];
    header.extend(MISS_HEADERS);
    header.extend(["faults w/nf/f", "compute µs p50/p99/max", "sense→actuate µs p50/p99/max"]);
    let rows = st.processes.iter().map(|p| {
        let live = p.liveness(now);
        let h = p.last;
        let dash = || "—".to_string();
        let mut cells = vec![
            Cell::from(p.kind.name()),
            Cell::from(live.name()).style(liveness_style(live)),
            Cell::from(h.map_or_else(dash, |h| h.pid.to_string())),
            Cell::from(p.rate_hz(now).map_or_else(dash, |r| format!("{r:.1}"))),
            Cell::from(h.map_or_else(dash, |h| h.cycles.to_string())),
        ];
        for k in MissKind::ALL {
            let n = h.map(|h| h.miss(k));
            let style = if n.is_some_and(|n| n > 0) && k != MissKind::LateStart {
                Style::new().fg(Color::Yellow)
            } else {
                Style::new()
            };
            cells.push(Cell::from(n.map_or_else(dash, |n| n.to_string())).style(style));
        }
        // Graded faults of the plant's safety envelope (warning / non-fatal / fatal).
        let faults = match (p.kind, h) {
            (ProcessKind::Plant, Some(h)) => {
                let [w, n, f] = h.fault_grades;
                let style = if f > 0 {
                    Style::new().fg(Color::Red)
                } else if n > 0 {
                    Style::new().fg(Color::Yellow)
                } else {
                    Style::new()
                };
                Cell::from(format!("{w}/{n}/{f}")).style(style)
            }
            _ => Cell::from(""),
        };
        cells.push(faults);
        cells.push(Cell::from(triple(&p.compute_summary(now).0)));
        cells.push(Cell::from(if p.kind == ProcessKind::Plant {
            triple(&st.sense_to_actuate.summary(now))
        } else {
            String::new()
        }));
        Row::new(cells)
    });
    let widths = [
        Constraint::Length(10),
        Constraint::Length(8),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(9),
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Length(7),
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Length(10),
        Constraint::Length(13),
        Constraint::Length(22),
        Constraint::Length(28),
    ];
    Table::new(rows, widths).header(Row::new(header).style(Style::new().add_modifier(Modifier::BOLD))).block(
        Block::new().borders(Borders::ALL).title(format!(
            " processes (misses since start; latencies: last {LATENCY_WINDOW_S} s, plant compute: last heartbeat) "
        )),
    )
}

/// Points of one chart line.
type Series = Vec<(f64, f64)>;

fn fmt_axis(x: f64) -> String {
    if x.abs() >= 100.0 { format!("{x:.0}") } else { format!("{x:.2}") }
}

fn render_charts(frame: &mut Frame, st: &MonitorState, area: Rect) {
    let rows = Layout::vertical([Constraint::Ratio(1, 2), Constraint::Ratio(1, 2)]).split(area);
    let t_max = st.chart.points.back().map_or(CHART_SPAN_S, |p| p.t_s.max(CHART_SPAN_S));
    let x_bounds = [t_max - CHART_SPAN_S, t_max];
    for (j, joint) in ["hip", "knee"].iter().enumerate() {
        let cols = Layout::horizontal([Constraint::Ratio(1, 4); 4]).split(rows[j]);
        for (c, kind) in ChartKind::ALL.iter().enumerate() {
            let (actual, reference): (Series, Series) = st
                .chart
                .points
                .iter()
                .map(|p| {
                    let (a, r) = kind.values(p, j);
                    ((p.t_s, a), (p.t_s, r))
                })
                .unzip();
            let (lo, hi) = actual
                .iter()
                .chain(&reference)
                .map(|(_, y)| *y)
                .filter(|y| y.is_finite())
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| (lo.min(y), hi.max(y)));
            let (lo, hi) = if lo.is_finite() {
                let pad = ((hi - lo) * 0.05).max(1e-3);
                (lo - pad, hi + pad)
            } else {
                (-1.0, 1.0)
            };
            let (na, nr) = kind.names();
            let datasets = vec![
                Dataset::default()
                    .name(na)
                    .marker(Marker::Braille)
                    .graph_type(GraphType::Line)
                    .style(Style::new().fg(Color::Cyan))
                    .data(&actual),
                Dataset::default()
                    .name(nr)
                    .marker(Marker::Braille)
                    .graph_type(GraphType::Line)
                    .style(Style::new().fg(Color::Yellow))
                    .data(&reference),
            ];
            let chart = Chart::new(datasets)
                .block(Block::new().borders(Borders::ALL).title(format!(" {joint}: {na} vs {nr} [{}] ", kind.unit())))
                .x_axis(
                    Axis::default()
                        .bounds(x_bounds)
                        .labels([format!("{:.0}s", x_bounds[0].max(0.0)), format!("{:.0}s", x_bounds[1])]),
                )
                .y_axis(Axis::default().bounds([lo, hi]).labels([fmt_axis(lo), fmt_axis(hi)]));
            frame.render_widget(chart, cols[c]);
        }
    }
}

fn rms_line<'a>(st: &MonitorState) -> Paragraph<'a> {
    let text = match st.rms.rms() {
        Some((exo, human)) => format!(
            "tracking RMS so far (t ≥ {RMS_FROM_S} s, {} samples): exo q_e−q_ed hip {:.2} knee {:.2} mrad │ human q_h−q_d hip {:.2} knee {:.2} mrad",
            st.rms.n,
            exo[0] * 1e3,
            exo[1] * 1e3,
            human[0] * 1e3,
            human[1] * 1e3
        ),
        None => format!("tracking RMS: no sample with t ≥ {RMS_FROM_S} s yet"),
    };
    Paragraph::new(text)
}

fn latency_table<'a>(st: &MonitorState) -> Table<'a> {
    let now = st.now_ns;
    let mut rows = Vec::new();
    let mut push = |who: &str, what: &str, window: String, s: LatencySummary| {
        let v = |x: u64| if s.count == 0 { "—".to_string() } else { us(x) };
        rows.push(Row::new(vec![
            who.to_string(),
            what.to_string(),
            window,
            s.count.to_string(),
            v(s.p50_ns),
            v(s.p99_ns),
            v(s.p999_ns),
            v(s.max_ns),
        ]));
    };
    for p in &st.processes {
        let name = p.kind.name();
        let hb = p.last.unwrap_or_else(|| exo_shared::wire::Health::new(p.kind, 0));
        if p.kind == ProcessKind::Plant {
            push(name, "sense→actuate", format!("{LATENCY_WINDOW_S} s"), st.sense_to_actuate.summary(now));
            push(name, "sense→actuate", "attached".into(), st.sense_to_actuate_total.summary());
            push(name, "sense→actuate", "heartbeat".into(), hb.sense_to_actuate);
        } else {
            push(name, "compute", format!("{LATENCY_WINDOW_S} s"), p.compute.summary(now));
            push(name, "compute", "attached".into(), p.compute_total.summary());
        }
        push(name, "compute", "heartbeat".into(), hb.compute);
        push(name, "input hop", "heartbeat".into(), hb.input_latency);
    }
    let widths = [
        Constraint::Length(11),
        Constraint::Length(15),
        Constraint::Length(10),
        Constraint::Length(9),
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(10),
    ];
    Table::new(rows, widths)
        .header(
            Row::new(["process", "latency", "window", "count", "p50 µs", "p99 µs", "p99.9 µs", "max µs"])
                .style(Style::new().add_modifier(Modifier::BOLD)),
        )
        .block(
            Block::new()
                .borders(Borders::ALL)
                .title(" latency (window: sliding, since attaching, or the last 100 ms heartbeat) "),
        )
}

fn streams_widget<'a>(st: &MonitorState) -> Paragraph<'a> {
    let s = |p: &crate::live::state::ProcessView| format!("{} received, {} skipped", p.stream.received, p.stream.lost);
    let lines = vec![
        Line::from(format!(
            "truth: {} received, {} lost (gaps in seq), {} restarts; heartbeats {}",
            st.truth.received, st.truth.lost, st.truth.restarts, st.heartbeats
        )),
        Line::from(format!(
            "state: {}   estimate: {}   command: {}   (sampled for display; skipped samples are not lost)",
            s(st.process(ProcessKind::Plant)),
            s(st.process(ProcessKind::Observer)),
            s(st.process(ProcessKind::Controller)),
        )),
        Line::from(match &st.last_error {
            Some(e) => format!("last IPC error: {e}"),
            None => "no IPC error".into(),
        }),
    ];
    Paragraph::new(lines).block(Block::new().borders(Borders::ALL).title(" streams "))
}

fn footer_widget<'a>(ui: &Ui) -> Paragraph<'a> {
    let mut spans = vec![Span::raw("q quit  p/space pause  tab/1-3 view: ")];
    for v in View::ALL {
        let style = if v == ui.view { Style::new().add_modifier(Modifier::REVERSED) } else { Style::new() };
        spans.push(Span::styled(format!(" {} ", v.name()), style));
    }
    Paragraph::new(Line::from(spans)).style(Style::new().fg(Color::Gray))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::state::tests::{S, heartbeat, truth};
    use exo_shared::ipc::NodeInfo;
    use exo_shared::wire::{StageState, TorqueCommand};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;
    use ratatui::buffer::Buffer;

    /// A run 3 s in: plant running with 2 late commands, observer dead (its node died),
    /// controller stalled (last heartbeat 0.7 s old), 5 truth samples lost.
    fn known_state() -> MonitorState {
        let mut st = MonitorState::new("exo-demo", 1000 * S);
        st.attached =
            crate::live::state::Attached { state: true, estimate: true, command: true, truth: true, health: true };
        for i in 0..=30u64 {
            let stamp = 1000 * S + i * S / 10;
            let mut h = heartbeat(ProcessKind::Plant, 4242, stamp, i * 100, StageState::Running);
            h.misses[MissKind::CommandLate as usize] = 2;
            h.misses[MissKind::LateStart as usize] = 7;
            h.fault_grades = [12, 1, 0];
            h.compute = LatencySummary { count: 100, p50_ns: 11_000, p99_ns: 14_000, p999_ns: 15_000, max_ns: 16_500 };
            st.on_health(&h);
            st.on_health(&heartbeat(ProcessKind::Observer, 4243, stamp, i * 100, StageState::Running));
            if i <= 23 {
                st.on_health(&heartbeat(ProcessKind::Controller, 4244, stamp, i * 100, StageState::Running));
            }
        }
        st.on_nodes(
            &[
                NodeInfo { name: Some("exo-plant".into()), pid: Some(4242), alive: Some(true) },
                NodeInfo { name: Some("exo-observer".into()), pid: Some(4243), alive: Some(false) },
                NodeInfo { name: Some("exo-controller".into()), pid: Some(4244), alive: Some(true) },
            ],
            1003 * S,
        );
        for seq in (0..3000).filter(|s| !(2000..2005).contains(s)) {
            st.on_truth(&truth(seq));
        }
        for seq in 0..50 {
            st.on_command(&TorqueCommand {
                seq,
                t_sim_s: 0.0,
                stamp_ns: 1002 * S + seq,
                state_seq: seq,
                tau_con_nm: [0.0; 2],
                u_nm: [0.0; 2],
                q_ed_rad: [0.0; 2],
                dq_ed_rad_s: [0.0; 2],
                ddq_ed_rad_s2: [0.0; 2],
                tau_jhd_nm: [0.0; 2],
                tau_crt_nm: [0.0; 2],
                t_o_nm: [0.0; 2],
                compute_ns: 9_000,
                controller: 0,
                mode: 0,
            });
        }
        st.now_ns = 1003 * S + S / 100;
        st
    }

    fn draw(st: &MonitorState, ui: &Ui, w: u16, h: u16) -> Buffer {
        let mut t = Terminal::new(TestBackend::new(w, h)).unwrap();
        t.draw(|f| render(f, st, ui)).unwrap();
        t.backend().buffer().clone()
    }

    fn lines(b: &Buffer) -> Vec<String> {
        (0..b.area.height)
            .map(|y| (0..b.area.width).map(|x| b[(x, y)].symbol().to_string()).collect::<String>())
            .collect()
    }

    fn line_with<'a>(lines: &'a [String], needle: &str) -> &'a str {
        lines
            .iter()
            .find(|l| l.contains(needle))
            .unwrap_or_else(|| panic!("no line with {needle}:\n{}", lines.join("\n")))
    }

    #[test]
    fn the_overview_shows_states_misses_latencies_and_losses() {
        let st = known_state();
        let b = draw(&st, &Ui::default(), 160, 44);
        let l = lines(&b);
        let all = l.join("\n");
        assert!(all.contains("prefix exo-demo"), "{all}");
        assert!(all.contains("samples 2995 received, 5 lost"), "{all}");
        assert!(all.contains("t_sim 2.999 s"), "{all}");
        let plant = line_with(&l, "│plant");
        assert!(plant.contains("running") && plant.contains("4242"), "{plant}");
        assert!(plant.contains("1000.0"), "rate: {plant}");
        assert!(plant.contains("11.0/14.0/16.5"), "plant compute from its heartbeat: {plant}");
        assert!(plant.contains("20.0/20.0/20.0"), "sense→actuate from truth: {plant}");
        let cells: Vec<&str> = plant.split_whitespace().collect();
        assert!(cells.contains(&"2") && cells.contains(&"7"), "late 2, late start 7: {plant}");
        assert!(plant.contains("12/1/0"), "graded faults warning/non-fatal/fatal: {plant}");
        let (x, y) = find(&b, "12/1/0");
        assert_eq!(b[(x, y)].fg, Color::Yellow, "a non-fatal fault is flagged");
        let observer = line_with(&l, "│observer");
        assert!(observer.contains("dead"), "{observer}");
        let controller = line_with(&l, "│controller");
        assert!(controller.contains("stalled") && controller.contains("9.0/9.0/9.0"), "{controller}");
        for title in ["hip: q_h vs q_d", "hip: q_e vs q_ed", "hip: T_o vs τ_h", "knee: τ_Jh vs τ_Jhd"] {
            assert!(all.contains(title), "chart {title} missing:\n{all}");
        }
        assert!(all.contains("exo q_e−q_ed hip 2.00 knee 4.00 mrad"), "{all}");
        assert!(all.contains("human q_h−q_d hip 1.00 knee 0.00 mrad"), "{all}");
        // Styles: dead is red, the lost count is red.
        let (x, y) = find(&b, "dead");
        assert_eq!(b[(x, y)].fg, Color::Red);
        let (x, y) = find(&b, "5 lost");
        assert_eq!(b[(x, y)].fg, Color::Red);
    }

    fn find(b: &Buffer, needle: &str) -> (u16, u16) {
        let l = lines(b);
        for (y, line) in l.iter().enumerate() {
            if let Some(byte) = line.find(needle) {
                return (line[..byte].chars().count() as u16, y as u16);
            }
        }
        panic!("{needle} not on screen");
    }

    #[test]
    fn keys_switch_views_pause_and_quit() {
        let st = known_state();
        let mut ui = Ui::default();
        let key = |c| KeyEvent::new(c, KeyModifiers::NONE);
        assert_eq!(on_key(&mut ui, key(KeyCode::Tab), &st), Action::None);
        assert_eq!(ui.view, View::Charts);
        on_key(&mut ui, key(KeyCode::Char('3')), &st);
        assert_eq!(ui.view, View::Latency);
        let l = lines(&draw(&st, &ui, 120, 40));
        let all = l.join("\n");
        assert!(all.contains("sense→actuate"), "{all}");
        assert!(all.contains("2995 received, 5 lost"), "{all}");
        let ctl = line_with(&l, "│controller  compute");
        assert!(ctl.contains("50"), "{ctl}");
        on_key(&mut ui, key(KeyCode::BackTab), &st);
        assert_eq!(ui.view, View::Charts);
        // Pausing freezes the state shown.
        on_key(&mut ui, key(KeyCode::Char('p')), &st);
        let mut later = st.clone();
        later.on_truth(&truth(3000));
        let all = lines(&draw(&later, &ui, 120, 40)).join("\n");
        assert!(all.contains("[PAUSED]") && all.contains("2995 received"), "{all}");
        on_key(&mut ui, key(KeyCode::Char(' ')), &st);
        assert!(ui.paused.is_none());
        assert_eq!(on_key(&mut ui, key(KeyCode::Char('q')), &st), Action::Quit);
        assert_eq!(on_key(&mut ui, KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL), &st), Action::Quit);
    }

    #[test]
    fn before_the_pipeline_exists_it_says_it_waits() {
        let st = MonitorState::new("later", 0);
        let all = lines(&draw(&st, &Ui::default(), 100, 30)).join("\n");
        assert!(all.contains("waiting for the pipeline `later`"), "{all}");
        assert!(all.contains("absent"), "{all}");
        // A tiny terminal does not panic.
        draw(&st, &Ui::default(), 20, 5);
    }
}
