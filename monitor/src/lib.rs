//! exo-monitor: looks at the exo-aan loop from outside.
//!
//! - [`live`]: the live view (`exo-monitor`), its headless JSON lines (`--headless`) and
//!   the recorder (`exo-monitor record`), attached read-only to a running pipeline.
//! - [`report`]: `exo-monitor report`, the paper's figures (PNG) and the metrics table
//!   from trace CSVs and metrics files.
//! - [`font`]: the run-time font the figures are drawn with.
//!
//! The binary (`src/main.rs`, flags in `src/cli.rs`) only parses the command line, calls
//! into this library and maps the result to an exit code.

pub mod font;
pub mod live;
pub mod report;
