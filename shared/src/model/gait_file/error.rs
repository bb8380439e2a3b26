//! Why a gait file was refused (MODEL.md [I-17]).

/// Why a gait file could not be read or fitted. Every message names what is wrong (the
/// setting, column, line or frame, the value); the file's path is named by the caller
/// (`ScenarioError::Reference`) except for [`GaitFileError::Io`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GaitFileError {
    /// The file could not be opened or read.
    #[error("cannot read the gait file {path}: {reason}")]
    Io {
        /// The file.
        path: String,
        /// The OS's reason.
        reason: String,
    },
    /// `format = "auto"` and the extension is none of the known ones.
    #[error(
        "cannot tell the gait file's format from its extension {extension:?}: the known ones are .mot, .sto, .c3d \
         and .csv (any case); rename the file or set reference.file.format = \"mot\" | \"sto\" | \"c3d\" | \"csv\""
    )]
    UnknownFormat {
        /// The extension found (empty if none).
        extension: String,
    },
    /// A setting of `[reference.file]` is out of its range.
    #[error("reference.file.{key} = {value}: {reason}")]
    Setting {
        /// The key, e.g. `harmonics`.
        key: String,
        /// Its value.
        value: String,
        /// What it must be.
        reason: String,
    },
    /// `in_degrees = "auto"` and the file does not say its unit.
    #[error("{reason}; set reference.file.in_degrees = true (degrees) or false (radians)")]
    UnknownUnit {
        /// Why the unit cannot be told.
        reason: String,
    },
    /// The file's header is malformed (no `endheader`, no column names, a bad `inDegrees=`).
    #[error("malformed header: {reason}")]
    Header {
        /// What is wrong, with the line.
        reason: String,
    },
    /// A data row is malformed (wrong number of values, a value that is no number).
    #[error("malformed row at line {line}: {reason}")]
    Row {
        /// The line in the file, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A column asked for is not in the file.
    #[error("no column {column:?} (reference.file.{key}); columns found: {}", found.join(", "))]
    MissingColumn {
        /// The setting, `hip_column` or `knee_column`.
        key: String,
        /// The column asked for.
        column: String,
        /// The columns the file has.
        found: Vec<String>,
    },
    /// The file has no time column.
    #[error("no time column (looked for {expected}); columns found: {}", found.join(", "))]
    MissingTime {
        /// The names looked for.
        expected: String,
        /// The columns the file has.
        found: Vec<String>,
    },
    /// More than one column or point matches the name asked for.
    #[error("{name:?} (reference.file.{key}) is ambiguous: it matches {}; give the full name", matches.join(", "))]
    Ambiguous {
        /// The setting.
        key: String,
        /// The name asked for.
        name: String,
        /// The columns or point labels it matches.
        matches: Vec<String>,
    },
    /// The time column does not increase strictly.
    #[error("the time does not increase at {at}: t = {t_s} s after t = {previous_s} s")]
    NotMonotonic {
        /// Where: `line N`, `frame N` or `sample N`.
        at: String,
        /// The time there, s.
        t_s: f64,
        /// The time of the sample before, s.
        previous_s: f64,
    },
    /// A time or angle is NaN, infinite or (C3D) an invalid point.
    #[error("{column:?} at {at} has no finite value ({value}); remove or fill the gap")]
    NonFinite {
        /// The column (or point label).
        column: String,
        /// Where: `line N`, `frame N (t = … s)` or `sample N`.
        at: String,
        /// What was found.
        value: String,
    },
    /// Too few samples for the harmonics.
    #[error(
        "too few samples for {harmonics} harmonics: the file has {samples}, the fit needs at least {needed} \
         (2 × harmonics + 2); use a longer file or fewer reference.file.harmonics"
    )]
    TooFewSamples {
        /// Samples in the file.
        samples: usize,
        /// Harmonics asked for.
        harmonics: u32,
        /// Samples needed.
        needed: usize,
    },
    /// `period_s` is longer than the samples cover.
    #[error(
        "reference.file.period_s = {period_s} s is longer than the file covers: its samples span {span_s} s \
         (t = {first_s} s … {last_s} s), and the period may exceed that by one sample step at most ({max_s} s)"
    )]
    PeriodTooLong {
        /// The period asked for, s.
        period_s: f64,
        /// last − first sample time, s.
        span_s: f64,
        /// The first sample's time, s.
        first_s: f64,
        /// The last sample's time, s.
        last_s: f64,
        /// The longest period accepted, s.
        max_s: f64,
    },
    /// The samples do not determine the series (e.g. the same few phases repeated).
    #[error(
        "the samples do not determine {harmonics} harmonics of a {period_s} s cycle (condition number {condition:.3e}); \
         use fewer reference.file.harmonics or check period_s"
    )]
    IllConditioned {
        /// Harmonics asked for.
        harmonics: u32,
        /// The period, s.
        period_s: f64,
        /// The design matrix's condition number.
        condition: f64,
    },
    /// The fit's RMS residual exceeds `max_fit_residual_deg`.
    #[error(
        "the {joint} column {column:?} is not fitted well enough: RMS residual {residual_deg:.4}° > \
         reference.file.max_fit_residual_deg = {max_deg}°; raise harmonics, check period_s (one gait cycle), or \
         raise the limit"
    )]
    ResidualTooLarge {
        /// `hip` or `knee`.
        joint: String,
        /// The column.
        column: String,
        /// The RMS residual, degrees.
        residual_deg: f64,
        /// The limit, degrees.
        max_deg: f64,
    },
    /// The file is not a C3D file the reader understands.
    #[error("not a readable C3D file: {reason}")]
    C3d {
        /// The reader's reason.
        reason: String,
    },
    /// A C3D point asked for is not in the file.
    #[error(
        "no C3D point {point:?} (reference.file.{key}; a label \"<subject>:{point}\" matches too); point labels \
         found: {}",
        found.join(", ")
    )]
    MissingPoint {
        /// The setting, `hip_column` or `knee_column`.
        key: String,
        /// The point asked for.
        point: String,
        /// The point labels the file has.
        found: Vec<String>,
    },
}
