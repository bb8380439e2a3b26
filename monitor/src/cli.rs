//! The command line (clap derive). Each subcommand's flags convert into the library's
//! config type; new subcommands (`record`, the default live TUI) go into [`Command`].

use clap::{ArgGroup, Args, Parser, Subcommand};
use exo_monitor::report::ReportConfig;
use std::path::PathBuf;

/// The exo-aan monitor.
#[derive(Parser, Debug)]
#[command(name = "exo-monitor", version, about = "Looks at the exo-aan loop: figures and metrics of its runs")]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Option<Command>,
}

/// The subcommands.
#[derive(Subcommand, Debug)]
pub enum Command {
    /// Figures like the paper's Figs. 3–7 (PNG), table.md and report.md from traces
    /// and/or a metrics file.
    Report(ReportArgs),
}

/// `exo-monitor report (--trace FILE... | --matrix METRICS.json) --out DIR`
#[derive(Args, Debug)]
#[command(group(ArgGroup::new("input").required(true).multiple(true).args(["trace", "matrix"])))]
pub struct ReportArgs {
    /// Trace CSV(s) to plot; labelled by their metrics record when --matrix names them,
    /// else by the file stem `<controller>_p<NNN>` (e.g. apc_p035 → APC, 35 %).
    #[arg(long = "trace", value_name = "FILE", num_args = 1..)]
    pub trace: Vec<PathBuf>,
    /// Metrics file ({"runs": [...]}, as written by `exo-sim matrix --out DIR --traces`);
    /// the runs' trace paths are relative to its folder.
    #[arg(long, value_name = "METRICS.json")]
    pub matrix: Option<PathBuf>,
    /// Output directory (created if missing); existing report files are replaced.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// TrueType font for all text [default: /usr/share/fonts/truetype/dejavu/DejaVuSans.ttf,
    /// Debian package fonts-dejavu-core].
    #[arg(long, value_name = "FILE.ttf")]
    pub font: Option<PathBuf>,
}

impl ReportArgs {
    /// The library's config.
    pub fn into_config(self) -> ReportConfig {
        ReportConfig { traces: self.trace, matrix: self.matrix, out: self.out, font: self.font }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn the_command_line_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn report_takes_several_traces_and_a_matrix() {
        let cli = Cli::try_parse_from([
            "exo-monitor",
            "report",
            "--trace",
            "a.csv",
            "b.csv",
            "--trace",
            "c.csv",
            "--matrix",
            "m.json",
            "--out",
            "o",
        ])
        .unwrap();
        let Some(Command::Report(args)) = cli.command else { panic!("not report") };
        let cfg = args.into_config();
        assert_eq!(cfg.traces, [PathBuf::from("a.csv"), PathBuf::from("b.csv"), PathBuf::from("c.csv")]);
        assert_eq!(cfg.matrix, Some(PathBuf::from("m.json")));
        assert_eq!(cfg.out, PathBuf::from("o"));
    }

    #[test]
    fn report_needs_an_input_and_an_output() {
        assert!(Cli::try_parse_from(["exo-monitor", "report", "--out", "o"]).is_err());
        assert!(Cli::try_parse_from(["exo-monitor", "report", "--trace", "a.csv"]).is_err());
    }
}
