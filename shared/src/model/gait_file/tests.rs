use super::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::f64::consts::TAU;
use std::fs;
use std::path::PathBuf;

/// A unique folder per test, removed afterwards.
struct TempDir(PathBuf);

impl TempDir {
    fn new(test: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("exo-gait-file-{}-{test}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        Self(dir)
    }

    fn write(&self, name: &str, text: &str) -> PathBuf {
        let path = self.0.join(name);
        fs::write(&path, text).unwrap();
        path
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = fs::remove_dir_all(&self.0);
    }
}

/// A known angle in the file's own convention, degrees: c0 + Σ_{i=1..3} (a sin iωτ + b cos iωτ).
#[derive(Clone, Copy)]
struct Wave {
    c0: f64,
    a: [f64; 3],
    b: [f64; 3],
}

impl Wave {
    fn at(&self, omega: f64, tau: f64) -> f64 {
        let mut v = self.c0;
        for i in 0..3 {
            let x = (i + 1) as f64 * omega * tau;
            v += self.a[i] * x.sin() + self.b[i] * x.cos();
        }
        v
    }
}

/// OpenSim's hip flexion and (gait2392) knee angle, negative in flexion, degrees.
const HIP: Wave = Wave { c0: 20.0, a: [25.0, 0.0, 2.0], b: [-6.0, 5.0, 0.0] };
const KNEE: Wave = Wave { c0: -30.0, a: [20.0, -3.0, 0.0], b: [0.0, 15.0, 1.5] };

/// The fitted joint `j` is offset + sign × wave, every coefficient within `tol_deg`.
fn assert_series(s: &FourierSeries, j: usize, offset_deg: f64, sign: f64, w: &Wave, tol_deg: f64) {
    let close = |what: &str, got_rad: f64, want_deg: f64| {
        let got = got_rad.to_degrees();
        assert!((got - want_deg).abs() < tol_deg, "joint {j} {what}: fitted {got}°, expected {want_deg}°");
    };
    close("c0", s.c0[j], offset_deg + sign * w.c0);
    for i in 0..MAX_HARMONICS {
        let (a, b) = if i < 3 { (sign * w.a[i], sign * w.b[i]) } else { (0.0, 0.0) };
        close(&format!("a[{}]", i + 1), s.a[j][i], a);
        close(&format!("b[{}]", i + 1), s.b[j][i], b);
    }
}

/// Rows `[time, hip, knee]` of the two waves at `times` (τ = t − t0), in degrees or radians.
fn rows(times: &[f64], t0: f64, period_s: f64, degrees: bool) -> Vec<[f64; 3]> {
    let omega = TAU / period_s;
    let unit = |v: f64| if degrees { v } else { v.to_radians() };
    times.iter().map(|&t| [t, unit(HIP.at(omega, t - t0)), unit(KNEE.at(omega, t - t0))]).collect()
}

fn times(t0: f64, dt: f64, n: usize) -> Vec<f64> {
    (0..n).map(|k| t0 + k as f64 * dt).collect()
}

const OPENSIM4_HEADER: &str = "Coordinates\nversion=1\nnRows=121\nnColumns=5\ninDegrees=yes\n\nUnits are S.I. \
    units (second, meters, Newtons, ...)\nIf the header above contains a line with 'inDegrees', this indicates \
    whether rotational values are in degrees (yes) or radians (no).\n\nendheader\n";

/// An OpenSim 4 `.mot`: header, tab-separated, with a column before and after ours.
fn mot(header: &str, data: &[[f64; 3]]) -> String {
    let mut s = format!("{header}time\tpelvis_tilt\thip_flexion_r\tknee_angle_r\tankle_angle_r\n");
    for r in data {
        s += &format!("\t{:.9}\t{:.9}\t{:.12}\t{:.12}\t{:.9}\n", r[0], -3.0, r[1], r[2], 1.0);
    }
    s
}

fn file_params() -> GaitFileParams {
    GaitFileParams::default()
}

/// One cycle sampled at both ends (first and last sample at the same phase) fits
/// exactly with the default period (the span); degrees from the header, the default
/// mapping (hip +90°, knee as is).
#[test]
fn mot_one_cycle_both_ends_fits_exactly_with_the_default_period() {
    let dir = TempDir::new("mot_both_ends");
    let t = times(0.0, 0.01, 121);
    let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&t, 0.0, 1.2, true)));
    let (samples, fit) = load(&path, &file_params()).unwrap();
    assert_eq!(samples.format, GaitFormat::Mot);
    assert!(samples.in_degrees);
    assert_eq!(samples.columns, ["hip_flexion_r".to_owned(), "knee_angle_r".to_owned()]);
    assert_eq!((samples.time_s.len(), fit.samples), (121, 121));
    assert!((samples.q_rad[0][0] - (90.0 + HIP.at(1.0, 0.0)).to_radians()).abs() < 1e-12);
    assert!((fit.period_s - 1.2).abs() < 1e-12 && (fit.series.omega - TAU / 1.2).abs() < 1e-10);
    assert_eq!(fit.series.n, 8);
    assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6, "{:?}", fit.residual_deg);
    assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
    assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-6);
    // value() is the series: at each sample, the sample.
    for k in [0, 37, 120] {
        let q = fit.series.value(samples.time_s[k]);
        assert!((q[0] - samples.q_rad[0][k]).abs() < 1e-9 && (q[1] - samples.q_rad[1][k]).abs() < 1e-9);
    }
}

/// The gait reference built from the fit is the same function as `value()` (the hip's
/// sign flip of Eq. 33 is undone exactly).
#[test]
fn gait_reference_from_the_fit_is_the_series() {
    let dir = TempDir::new("reference");
    let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
    let (_, fit) = load(&path, &file_params()).unwrap();
    let g = crate::model::GaitReference::from_series(&fit.series);
    for k in 0..50 {
        let tau = k as f64 * 0.05;
        let (q, v) = (g.at(tau).q, fit.series.value(tau));
        assert!((q[0] - v[0]).abs() < 1e-12 && (q[1] - v[1]).abs() < 1e-12);
    }
}

/// An older `.mot` (no `version=`, whitespace-separated) in radians, two cycles without
/// the closing sample, `period_s` set; a non-default mapping (signs −1, offsets).
#[test]
fn old_mot_in_radians_with_period_and_mapping() {
    let dir = TempDir::new("old_mot");
    let t = times(0.0, 0.008, 200);
    let mut text =
        "gait.mot\nnRows=200\nnColumns=3\ninDegrees=no\nendheader\ntime hip_flexion_r knee_angle_r\n".to_owned();
    for r in rows(&t, 0.0, 0.8, false) {
        text += &format!("{:.9}   {:.14} {:.14}\n", r[0], r[1], r[2]);
    }
    let path = dir.write("OLD.MOT", &text);
    let p = GaitFileParams {
        period_s: Some(0.8),
        hip_map_offset_deg: 100.0,
        hip_map_sign: -1.0,
        knee_map_offset_deg: 5.0,
        knee_map_sign: -1.0,
        ..file_params()
    };
    let (samples, fit) = load(&path, &p).unwrap();
    assert!(!samples.in_degrees);
    assert!((fit.series.omega - TAU / 0.8).abs() < 1e-12 && fit.period_s == 0.8);
    assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6, "{:?}", fit.residual_deg);
    assert_series(&fit.series, 0, 100.0, -1.0, &HIP, 1e-6);
    assert_series(&fit.series, 1, 5.0, -1.0, &KNEE, 1e-6);
}

/// One cycle without its closing sample: `period_s` = span + one step is accepted and
/// exact; the default period (the span) is not the cycle and does not fit exactly.
#[test]
fn one_cycle_without_the_closing_sample_needs_period_s() {
    let dir = TempDir::new("open_cycle");
    let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 100), 0.0, 1.0, true)));
    let (_, fit) = load(&path, &GaitFileParams { period_s: Some(1.0), ..file_params() }).unwrap();
    assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6);
    assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
    let loose = GaitFileParams { max_fit_residual_deg: 90.0, ..file_params() };
    let (_, fit) = load(&path, &loose).unwrap();
    assert!(fit.residual_deg[0] > 0.01, "{:?}", fit.residual_deg);
}

/// A `.sto` in radians starting at t = 3.5 s: τ counts from the first sample; 1.5 cycles
/// of a 2 s period.
#[test]
fn sto_in_radians_with_a_time_offset() {
    let dir = TempDir::new("sto");
    let t = times(3.5, 0.01, 301);
    let mut text =
        "Storage file\nversion=1\nnRows=301\nnColumns=3\ninDegrees=no\nendheader\ntime\thip_flexion_r\tknee_angle_r\n"
            .to_owned();
    for r in rows(&t, 3.5, 2.0, false) {
        text += &format!("{:.9}\t{:.14}\t{:.14}\n", r[0], r[1], r[2]);
    }
    let path = dir.write("ik.sto", &text);
    let (samples, fit) = load(&path, &GaitFileParams { period_s: Some(2.0), ..file_params() }).unwrap();
    assert_eq!(samples.format, GaitFormat::Sto);
    assert!((samples.time_s[0] - 3.5).abs() < 1e-12);
    assert!(fit.residual_deg[0] < 1e-6 && fit.residual_deg[1] < 1e-6, "{:?}", fit.residual_deg);
    assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
    assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-6);
}

/// A CSV with comments, spaces and quotes, degrees set, Plug-in-Gait-like knee (flexion
/// positive, sign −1), Gaussian noise of σ = 0.2°: the residual is about σ, the
/// coefficients within a few standard errors.
#[test]
fn csv_with_noise_has_the_noise_as_residual() {
    let dir = TempDir::new("csv_noise");
    let sigma = 0.2;
    let mut rng = ChaCha8Rng::seed_from_u64(14);
    let noise = Normal::new(0.0, sigma).unwrap();
    let mut text = "# a recorded gait, angles in degrees\n\"Time\", hip_deg , knee_deg,grf\n".to_owned();
    for r in rows(&times(0.0, 0.001, 2001), 0.0, 2.0, true) {
        let (h, k) = (r[1] + noise.sample(&mut rng), -r[2] + noise.sample(&mut rng));
        text += &format!("{:.4},{h:.6},{k:.6},700\n", r[0]);
    }
    let path = dir.write("gait.CSV", &text);
    let p = GaitFileParams {
        hip_column: "hip_deg".to_owned(),
        knee_column: "KNEE_DEG".to_owned(),
        in_degrees: InDegrees::Set(true),
        knee_map_sign: -1.0,
        ..file_params()
    };
    let (samples, fit) = load(&path, &p).unwrap();
    assert_eq!((samples.format, samples.columns[1].as_str()), (GaitFormat::Csv, "knee_deg"));
    // E[RMS²] = σ² (1 − (2n + 1)/m).
    let expected = sigma * (1.0 - 17.0 / 2001.0f64).sqrt();
    for j in 0..2 {
        assert!((fit.residual_deg[j] - expected).abs() < 0.1 * sigma, "{:?} vs {expected}", fit.residual_deg);
    }
    // Standard error of a coefficient σ √(2/m) ≈ 0.006°.
    assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 0.04);
    // knee file value −KNEE, mapped with −1: KNEE again.
    assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 0.04);
}

/// CSV time column names: `time`, `time_s`, `t` (any case); radians when set so.
#[test]
fn csv_time_names_and_radians() {
    let dir = TempDir::new("csv_time");
    for name in ["time_s", "T"] {
        let mut text = format!("{name},hip_flexion_r,knee_angle_r\n");
        for r in rows(&times(0.0, 0.01, 101), 0.0, 1.0, false) {
            text += &format!("{},{:.14},{:.14}\n", r[0], r[1], r[2]);
        }
        let path = dir.write("g.csv", &text);
        let (_, fit) = load(&path, &GaitFileParams { in_degrees: InDegrees::Set(false), ..file_params() }).unwrap();
        assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
        assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-6);
    }
}

/// A CSV with `in_degrees = "auto"` is refused: a CSV does not say its unit.
#[test]
fn csv_needs_in_degrees() {
    let dir = TempDir::new("csv_unit");
    let path = dir.write("g.csv", "time,hip_flexion_r,knee_angle_r\n0,1,2\n");
    let e = read(&path, &file_params()).unwrap_err();
    assert!(matches!(e, GaitFileError::UnknownUnit { .. }), "{e}");
    let m = e.to_string();
    assert!(m.contains("CSV") && m.contains("in_degrees = true"), "{m}");
}

const HIP_POINT: &str = "Subject:RHipAngles";

/// A C3D with Plug-in Gait-like angle points written by c3dio: `points[k]` per frame
/// (label, [x, y, z] or `None` for an invalid point).
fn write_c3d(
    path: &Path,
    labels: &[&str],
    rate_hz: f32,
    frames: usize,
    point: impl Fn(usize, usize) -> Option<[f32; 3]>,
) {
    use c3dio::{C3d, MarkerPoint};
    let mut c3d = C3d::new();
    for group in ["POINT", "ANALOG", "EVENT", "EVENT_CONTEXT", "FORCE_PLATFORM", "MANUFACTURER", "SEG", "TRIAL"] {
        c3d.parameters.insert_group(group, String::new());
    }
    c3d.points.labels = labels.iter().map(|l| l.to_string()).collect();
    c3d.points.descriptions = labels.iter().map(|_| "angle".to_owned()).collect();
    c3d.points.units = ['d', 'e', 'g', ' '];
    c3d.points.frame_rate = rate_hz;
    c3d.points.scale_factor = 1.0;
    c3d.points.first_frame = 1;
    c3d.points.last_frame = frames as u16;
    for k in 0..frames {
        let row = (0..labels.len())
            .map(|i| match point(k, i) {
                Some([x, y, z]) => MarkerPoint::new(x, y, z),
                None => MarkerPoint { residual: -1.0, ..MarkerPoint::new(0.0, 0.0, 0.0) },
            })
            .collect();
        c3d.points.push_row(row);
    }
    c3d.write_path(path.to_path_buf()).unwrap();
}

/// The gait of HIP / KNEE at 100 Hz over one 1 s cycle (both ends): hip flexion in the
/// hip point's x, the knee's flexion (positive, Plug-in Gait) in the knee point's z,
/// other components and points hold decoys.
fn gait_c3d(path: &Path) {
    let labels = ["LASI", HIP_POINT, "Subject:RKneeAngles ", "RAnkleAngles"];
    write_c3d(path, &labels, 100.0, 101, |k, i| {
        let tau = k as f64 / 100.0;
        let (h, kn) = (HIP.at(TAU, tau) as f32, -KNEE.at(TAU, tau) as f32);
        Some(match i {
            1 => [h, 7.0, -4.0],
            2 => [3.0, -9.0, kn],
            _ => [100.0, 200.0, 300.0],
        })
    });
}

/// C3D, read with the same crate that wrote it: points by name (the `Subject:` prefix
/// and padding accepted), components, time from the frame rate, degrees for auto.
#[test]
fn c3d_angle_points() {
    let dir = TempDir::new("c3d");
    let path = dir.0.join("trial.c3d");
    gait_c3d(&path);
    let p = GaitFileParams {
        hip_column: "RHipAngles".to_owned(),
        knee_column: "RKneeAngles".to_owned(),
        knee_component: 2,
        knee_map_sign: -1.0,
        ..file_params()
    };
    let (samples, fit) = load(&path, &p).unwrap();
    assert_eq!(samples.format, GaitFormat::C3d);
    assert!(samples.in_degrees);
    assert_eq!(samples.columns, [format!("{HIP_POINT}[0]"), "Subject:RKneeAngles[2]".to_owned()]);
    assert_eq!(samples.time_s.len(), 101);
    assert!(samples.time_s[0] == 0.0 && (samples.time_s[100] - 1.0).abs() < 1e-12);
    assert!((fit.period_s - 1.0).abs() < 1e-9);
    // f32 storage: ~1e-5° rounding.
    assert!(fit.residual_deg[0] < 1e-4 && fit.residual_deg[1] < 1e-4, "{:?}", fit.residual_deg);
    assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-4);
    assert_series(&fit.series, 1, 0.0, 1.0, &KNEE, 1e-4);
    // The full label works too.
    let full = GaitFileParams { hip_column: HIP_POINT.to_owned(), ..p };
    assert_eq!(read(&path, &full).unwrap().q_rad, samples.q_rad);
}

#[test]
fn c3d_errors_name_points_components_and_frames() {
    let dir = TempDir::new("c3d_errors");
    let path = dir.0.join("trial.c3d");
    gait_c3d(&path);
    let p =
        GaitFileParams { hip_column: "LHipAngles".to_owned(), knee_column: "RKneeAngles".to_owned(), ..file_params() };
    let e = read(&path, &p).unwrap_err();
    assert!(
        matches!(&e, GaitFileError::MissingPoint { key, point, .. } if key == "hip_column" && point == "LHipAngles")
    );
    let m = e.to_string();
    assert!(
        m.contains("LHipAngles") && m.contains("LASI, Subject:RHipAngles, Subject:RKneeAngles, RAnkleAngles"),
        "{m}"
    );

    let p =
        GaitFileParams { hip_column: "RHipAngles".to_owned(), knee_column: "RKneeAngles".to_owned(), ..file_params() };
    let e = read(&path, &GaitFileParams { hip_component: 3, ..p.clone() }).unwrap_err();
    assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "hip_component"), "{e}");
    assert!(e.to_string().contains("0, 1 or 2"), "{e}");

    // Two subjects: the bare name is ambiguous, both labels are named.
    let two = dir.0.join("two.c3d");
    write_c3d(&two, &["A:RHipAngles", "B:RHipAngles", "RKneeAngles"], 100.0, 30, |_, _| Some([1.0, 2.0, 3.0]));
    let e = read(&two, &p).unwrap_err();
    assert!(e.to_string().contains("A:RHipAngles, B:RHipAngles"), "{e}");
    assert!(read(&two, &GaitFileParams { hip_column: "B:RHipAngles".to_owned(), ..p.clone() }).is_ok());

    // An invalid point (a gap) at frame 6 (the 6th frame, first frame 1).
    let gap = dir.0.join("gap.c3d");
    write_c3d(&gap, &["RHipAngles", "RKneeAngles"], 100.0, 30, |k, i| (k != 5 || i != 1).then_some([1.0, 2.0, 3.0]));
    let e = read(&gap, &p).unwrap_err();
    assert!(
        matches!(&e, GaitFileError::NonFinite { column, at, .. } if column == "RKneeAngles[0]" && at.starts_with("frame 6 ")),
        "{e}"
    );

    // Not a C3D file.
    let junk = dir.write("junk.c3d", "time,hip\n0,1\n");
    let e = read(&junk, &p).unwrap_err();
    assert!(matches!(e, GaitFileError::C3d { .. }), "{e}");
    // A C3D header whose blocks are missing: an error, not a panic.
    let mut bytes = vec![0u8; 600];
    (bytes[0], bytes[1], bytes[16]) = (2, 0x50, 9);
    fs::write(dir.0.join("cut.c3d"), &bytes).unwrap();
    let e = read(&dir.0.join("cut.c3d"), &p).unwrap_err();
    assert!(matches!(e, GaitFileError::C3d { .. }), "{e}");
}

fn expect_err(path: &Path, p: &GaitFileParams) -> (GaitFileError, String) {
    let e = load(path, p).unwrap_err();
    let m = e.to_string();
    (e, m)
}

#[test]
fn missing_file_and_unknown_extension() {
    let dir = TempDir::new("missing");
    let path = dir.0.join("nowhere.mot");
    let (e, m) = expect_err(&path, &file_params());
    assert!(matches!(e, GaitFileError::Io { .. }));
    assert!(m.contains("nowhere.mot") && m.contains("No such file"), "{m}");

    let path = dir.write("walk.txt", "x");
    let (e, m) = expect_err(&path, &file_params());
    assert_eq!(e, GaitFileError::UnknownFormat { extension: "txt".to_owned() });
    assert!(m.contains("\"txt\"") && m.contains(".mot, .sto, .c3d and .csv") && m.contains("format"), "{m}");
    // An explicit format reads any name.
    let path = dir.write("walk.txt", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
    assert!(load(&path, &GaitFileParams { format: GaitFormat::Mot, ..file_params() }).is_ok());
    let path = dir.write("walk", "x");
    assert_eq!(expect_err(&path, &file_params()).0, GaitFileError::UnknownFormat { extension: String::new() });
}

#[test]
fn missing_columns_name_the_columns_found() {
    let dir = TempDir::new("columns");
    let path = dir.write("walk.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
    let (e, m) = expect_err(&path, &GaitFileParams { knee_column: "knee_angle_l".to_owned(), ..file_params() });
    assert!(matches!(&e, GaitFileError::MissingColumn { key, column, found }
        if key == "knee_column" && column == "knee_angle_l" && found.len() == 5));
    assert!(
        m.contains("\"knee_angle_l\"") && m.contains("time, pelvis_tilt, hip_flexion_r, knee_angle_r, ankle_angle_r"),
        "{m}"
    );

    let path = dir.write("g.csv", "seconds,hip_flexion_r,knee_angle_r\n0,1,2\n");
    let (e, m) = expect_err(&path, &GaitFileParams { in_degrees: InDegrees::Set(true), ..file_params() });
    assert!(matches!(e, GaitFileError::MissingTime { .. }));
    assert!(m.contains("\"time\" or \"time_s\" or \"t\"") && m.contains("seconds, hip_flexion_r, knee_angle_r"), "{m}");
}

/// Text of a small `.mot` (degrees) with `body` as its data rows.
fn small_mot(body: &str) -> String {
    format!("name\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\tankle\n{body}")
}

#[test]
fn malformed_rows_and_headers_name_the_line() {
    let dir = TempDir::new("malformed");
    // Line 6 holds a word.
    let path = dir.write("a.mot", &small_mot("0\t1\t2\t3\n0.1\tabc\t2\t3\n"));
    let (e, m) = expect_err(&path, &file_params());
    assert!(matches!(e, GaitFileError::Row { line: 6, .. }), "{m}");
    assert!(m.contains("line 6") && m.contains("hip_flexion_r") && m.contains("\"abc\""), "{m}");
    // Line 7 has a value missing.
    let path = dir.write("b.mot", &small_mot("0\t1\t2\t3\n0.1\t1\t2\t3\n0.2\t1\t2\n"));
    let (e, m) = expect_err(&path, &file_params());
    assert!(matches!(e, GaitFileError::Row { line: 7, .. }), "{m}");
    assert!(m.contains("3 values") && m.contains("4 columns"), "{m}");
    // CSV: line numbers count comments and blank lines too.
    let path = dir.write("c.csv", "# c\n\ntime,hip_flexion_r,knee_angle_r\n0,1,2\n0.1,,2\n");
    let (e, _) = expect_err(&path, &GaitFileParams { in_degrees: InDegrees::Set(true), ..file_params() });
    assert!(matches!(e, GaitFileError::Row { line: 5, .. }), "{e}");
    // No endheader.
    let path = dir.write("d.mot", "name\ninDegrees=yes\ntime\thip_flexion_r\tknee_angle_r\n0\t1\t2\n");
    let (e, m) = expect_err(&path, &file_params());
    assert!(matches!(e, GaitFileError::Header { .. }) && m.contains("endheader"), "{m}");
    // A bad inDegrees.
    let path = dir.write("e.mot", "name\ninDegrees=maybe\nendheader\ntime\thip_flexion_r\tknee_angle_r\n");
    let (e, m) = expect_err(&path, &file_params());
    assert!(matches!(e, GaitFileError::Header { .. }) && m.contains("line 2") && m.contains("maybe"), "{m}");
}

/// No `inDegrees=` in the header and `in_degrees = "auto"`: refused, asking to set it;
/// set, the file reads.
#[test]
fn mot_without_in_degrees_needs_the_setting() {
    let dir = TempDir::new("no_unit");
    let mut text = "name\nnRows=121\nendheader\ntime\thip_flexion_r\tknee_angle_r\n".to_owned();
    for r in rows(&times(0.0, 0.01, 121), 0.0, 1.2, true) {
        text += &format!("{}\t{:.12}\t{:.12}\n", r[0], r[1], r[2]);
    }
    let path = dir.write("a.mot", &text);
    let (e, m) = expect_err(&path, &file_params());
    assert!(matches!(e, GaitFileError::UnknownUnit { .. }));
    assert!(m.contains("inDegrees") && m.contains("reference.file.in_degrees = true"), "{m}");
    let (_, fit) = load(&path, &GaitFileParams { in_degrees: InDegrees::Set(true), ..file_params() }).unwrap();
    assert_series(&fit.series, 0, 90.0, 1.0, &HIP, 1e-6);
    // Setting it overrides the header: a degree file read as radians is not this gait.
    let path = dir.write("b.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
    let p = GaitFileParams { in_degrees: InDegrees::Set(false), ..file_params() };
    assert!((read(&path, &p).unwrap().q_rad[0][0] - (90f64.to_radians() + HIP.at(1.0, 0.0))).abs() < 1e-9);
    assert_eq!(p.in_degrees, InDegrees::Set(false));
    assert_eq!(file_params().in_degrees, InDegrees::Auto);
}

#[test]
fn time_must_increase_and_values_be_finite() {
    let dir = TempDir::new("time");
    let path = dir.write("a.mot", &small_mot("0\t1\t2\t3\n0.1\t1\t2\t3\n0.05\t1\t2\t3\n"));
    let (e, m) = expect_err(&path, &file_params());
    assert_eq!(e, GaitFileError::NotMonotonic { at: "line 7".to_owned(), t_s: 0.05, previous_s: 0.1 });
    assert!(m.contains("line 7") && m.contains("0.05") && m.contains("0.1"), "{m}");
    let path = dir.write("b.mot", &small_mot("0\t1\t2\t3\n0.1\t1\t2\t3\n0.1\t1\t2\t3\n"));
    assert!(matches!(expect_err(&path, &file_params()).0, GaitFileError::NotMonotonic { .. }));
    // NaN in the knee column at line 6 (a NaN in a column not read is no matter).
    let path = dir.write("c.mot", &small_mot("0\t1\t2\tnan\n0.1\t1\tNaN\t3\n"));
    let (e, m) = expect_err(&path, &file_params());
    assert_eq!(
        e,
        GaitFileError::NonFinite {
            column: "knee_angle_r".to_owned(),
            at: "line 6".to_owned(),
            value: "NaN".to_owned()
        }
    );
    assert!(m.contains("knee_angle_r") && m.contains("line 6"), "{m}");
    let path = dir.write("d.mot", &small_mot("0\t1\t2\t3\ninf\t1\t2\t3\n"));
    assert!(matches!(expect_err(&path, &file_params()).0, GaitFileError::NonFinite { column, .. } if column == "time"));
}

#[test]
fn too_few_samples_and_bad_periods() {
    let dir = TempDir::new("few");
    let path = dir.write("a.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.1, 10), 0.0, 0.9, true)));
    let (e, m) = expect_err(&path, &file_params());
    assert_eq!(e, GaitFileError::TooFewSamples { samples: 10, harmonics: 8, needed: 18 });
    assert!(m.contains("has 10") && m.contains("at least 18"), "{m}");
    let path = dir.write("b.mot", &small_mot(""));
    assert!(matches!(expect_err(&path, &file_params()).0, GaitFileError::TooFewSamples { samples: 0, .. }));

    let path = dir.write("c.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
    let (e, m) = expect_err(&path, &GaitFileParams { period_s: Some(1.5), ..file_params() });
    assert!(matches!(e, GaitFileError::PeriodTooLong { period_s: 1.5, .. }), "{m}");
    assert!(m.contains("1.5 s") && m.contains("span 1.2"), "{m}");
    for bad in [0.0, -1.0, f64::NAN] {
        let (e, m) = expect_err(&path, &GaitFileParams { period_s: Some(bad), ..file_params() });
        assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "period_s"), "{m}");
    }
    // 4 phases repeated over 3 cycles cannot determine 2 harmonics (5 unknowns).
    let path = dir.write("d.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.25, 12), 0.0, 1.0, true)));
    let p = GaitFileParams { harmonics: 2, period_s: Some(1.0), ..file_params() };
    assert!(matches!(expect_err(&path, &p).0, GaitFileError::IllConditioned { harmonics: 2, .. }));
}

#[test]
fn settings_out_of_range() {
    let dir = TempDir::new("settings");
    let path = dir.write("a.mot", &mot(OPENSIM4_HEADER, &rows(&times(0.0, 0.01, 121), 0.0, 1.2, true)));
    for h in [0, 17] {
        let (e, m) = expect_err(&path, &GaitFileParams { harmonics: h, ..file_params() });
        assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "harmonics"), "{m}");
        assert!(m.contains(&format!("harmonics = {h}")) && m.contains("1 to 16"), "{m}");
    }
    assert!(load(&path, &GaitFileParams { harmonics: 16, ..file_params() }).is_ok());
    let (e, m) = expect_err(&path, &GaitFileParams { knee_map_sign: 0.5, ..file_params() });
    assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "knee_map_sign"), "{m}");
    assert!(m.contains("0.5") && m.contains("1 or -1"), "{m}");
    let (e, _) = expect_err(&path, &GaitFileParams { hip_map_offset_deg: f64::INFINITY, ..file_params() });
    assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "hip_map_offset_deg"));
    let (e, _) = expect_err(&path, &GaitFileParams { max_fit_residual_deg: 0.0, ..file_params() });
    assert!(matches!(&e, GaitFileError::Setting { key, .. } if key == "max_fit_residual_deg"));
}

/// A knee like a square wave with 2 harmonics: refused, naming the column, its residual
/// and the limit; a looser limit accepts it and reports the same residual.
#[test]
fn a_poor_fit_is_refused_naming_the_column() {
    let dir = TempDir::new("residual");
    let mut text = "name\ninDegrees=yes\nendheader\ntime\thip_flexion_r\tknee_angle_r\n".to_owned();
    for k in 0..=100 {
        let t = k as f64 * 0.01;
        let knee = if ((t * 4.0) as usize).is_multiple_of(2) { -10.0 } else { -50.0 };
        text += &format!("{t}\t{:.12}\t{knee}\n", 20.0 + 25.0 * (TAU * t).sin());
    }
    let path = dir.write("a.mot", &text);
    let p = GaitFileParams { harmonics: 2, ..file_params() };
    let (e, m) = expect_err(&path, &p);
    let GaitFileError::ResidualTooLarge { joint, column, residual_deg, max_deg } = e else { panic!("{m}") };
    assert_eq!((joint.as_str(), column.as_str(), max_deg), ("knee", "knee_angle_r", 1.0));
    assert!(residual_deg > 5.0, "{residual_deg}");
    assert!(m.contains("knee_angle_r") && m.contains(&format!("{residual_deg:.4}")) && m.contains("= 1°"), "{m}");
    let (_, fit) = load(&path, &GaitFileParams { max_fit_residual_deg: 30.0, ..p }).unwrap();
    assert!(fit.residual_deg[0] < 1e-6 && (fit.residual_deg[1] - residual_deg).abs() < 1e-9);
}
