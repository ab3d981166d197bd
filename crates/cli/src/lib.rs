//! The filum command line as a library: the argument grammar ([`Cli`]), one handler per
//! subcommand, and [`run_json`], which runs a command in-process and returns the JSON report it
//! would print with `--json`. The `filum` binary and the Python package (`crates/python`) are
//! both thin layers over this crate, so a command's options, checks, messages and report are
//! the same wherever it is called from.

/// `print!` and `println!` for the whole binary, through [`out::write`]: writing to a closed
/// pipe or a full disk ends the process with one line on stderr instead of a panic.
macro_rules! print {
    ($($t:tt)*) => { $crate::out::write(format_args!($($t)*), false) };
}
macro_rules! println {
    ($($t:tt)*) => { $crate::out::write(format_args!($($t)*), true) };
}

mod commands;
mod out;
mod progress;

/// The typed `--json` report of every command: what each prints is its report type serialised,
/// so a key cannot drift from the field it comes from (`crates/cli/tests/reports.rs` reads
/// every command's output back into its type and checks the round trip).
pub mod reports {
    pub use crate::commands::bench::{RenderBench, SimBench};
    pub use crate::commands::report::PageReport as Report;
    pub use crate::commands::simulate::Report as Simulate;
    pub use crate::commands::slice::SliceFigure as Slice;
    pub use filum_compress::file::ExportReport as Export;
    pub use filum_compress::jobs::{FitRun as Fit, SweepReport as FitSweep};
    pub use filum_core::check::FileCheck as Check;
    pub use filum_recolour::jobs::{
        FamilyReport as DosFamily, InterpolateReport as DosInterpolate, MergeReport as Merge,
        RecolourReport as DosRecolour, StudyReport as DosStudy, SweepReport as DosSweep,
    };
    pub use filum_render::bcsdf_file::FileInfo as Info;
    pub use filum_render::job::{CompareReport as RenderCompare, Report as Render};
    pub use filum_render::queries::{QueryReport as Eval, SampleReport as Sample};
    pub use filum_render::scene::{SceneList, SceneSummary as Scene};
    pub use filum_report::compare::CompareReport as Compare;
    pub use filum_report::dataset::DatasetStudy;
    pub use filum_report::demo::DemoRun as Demo;
    pub use filum_report::spectra::{ShList, ShReport as Sh};
    pub use filum_simulate::dataset::DatasetManifest as DatasetMake;
    pub use filum_simulate::dataset::DatasetVerification as DatasetVerify;
    pub use filum_simulate::fiber::{FiberList, FiberSummary as Fiber};
    pub use filum_simulate::tabulate::TabulateReport as Tabulate;
}

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};

/// This build of filum: the package version and, where it was built from a git checkout, the
/// commit, e.g. `0.1.0 (git 3e94517c2a1f)` (`build.rs`). `filum --version` prints it and a
/// dataset's manifest records it for every table, so that a set can be made again by the same
/// code.
pub const VERSION: &str = env!("FILUM_VERSION");

/// Data-driven appearance of textile fibers: simulate, analyse, compress, recolour, render.
#[derive(Parser)]
#[command(name = "filum", version = VERSION, about, long_about = None, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate a fiber with the virtual goniometer into a table (or a shard of one).
    Simulate(commands::simulate::Args),
    /// Join the shards of one simulation into its table.
    Merge(commands::merge::Args),
    /// List the built-in fibers, print one as TOML, or check a description file.
    Fibers(commands::fibers::Args),
    /// Tabulate an analytic fiber model into a table file.
    Tabulate(commands::tabulate::Args),
    /// Describe a table: shape, resolution, metadata, bytes, albedo statistics.
    Info(commands::info::Args),
    /// Physical checks of a table: albedo, white furnace, reciprocity, z-mirror, bad values.
    Check(commands::check::Args),
    /// Picture one outgoing slice (theta_o by phi_o) as a false-colour heat map.
    Slice(commands::slice::Args),
    /// Fit Gaussian mixtures to a table (the compact model); --sweep for rate-distortion.
    Fit(commands::fit::Args),
    /// Errors of a model or table against a reference table, with comparison pictures.
    Compare(commands::compare::Args),
    /// Write a model file as readable JSON.
    Export(commands::export::Args),
    /// Spherical-harmonic spectra: error against SH levels for one or more tables.
    Sh(commands::sh::Args),
    /// Evaluate, sample or integrate a BCSDF at directions given in an .npy array.
    Eval(commands::eval::Args),
    /// Importance-sample outgoing directions for one incoming direction into an .npy file.
    Sample(commands::sample::Args),
    /// Measure speed (paths per second, noise against time) side by side in one run.
    Bench(commands::bench::Args),
    /// Path-trace a cloth scene shaded by a table, a mixture model or the analytic fiber.
    #[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
    Render(commands::render::Cmd),
    /// List the built-in scenes, print one as TOML, or check a scene file.
    Scenes(commands::scenes::Args),
    /// New depths of shade: sweeps, interpolation, the error study, recolouring a record.
    #[command(subcommand)]
    Dos(commands::dos::Sub),
    /// Reference tables traced to a target noise, with a manifest; and their study.
    #[command(subcommand)]
    Dataset(commands::dataset::Sub),
    /// Run the pipeline on the built-in fibers and write its results into a folder.
    Demo(commands::demo::Args),
    /// One static HTML page (no server, no network) from what `filum demo` wrote.
    Report(commands::report::Args),
    /// Tab completion for bash, zsh, fish, elvish or PowerShell: a script on stdout.
    Completions(commands::completions::Args),
}

impl Cli {
    /// The grammar of every command: the derived one, with a number that starts with `-`
    /// taken as a value everywhere, so that `--target-noise -0.5` reaches the check that says
    /// why it is refused instead of clap's "unexpected argument '-0'".
    pub fn grammar() -> clap::Command {
        fn negatives(c: clap::Command) -> clap::Command {
            c.allow_negative_numbers(true).mut_subcommands(negatives)
        }
        negatives(Cli::command())
    }

    /// Parses `args` (the program name first) by [`Self::grammar`].
    pub fn try_parse_args<I, T>(args: I) -> Result<Cli, clap::Error>
    where
        I: IntoIterator<Item = T>,
        T: Into<std::ffi::OsString> + Clone,
    {
        let mut grammar = Self::grammar();
        let matches = grammar.try_get_matches_from_mut(args)?;
        Cli::from_arg_matches(&matches).map_err(|e| e.format(&mut grammar))
    }

    /// Parses the process's arguments by [`Self::grammar`], exiting as clap does (status 2,
    /// or 0 for `--help` and `--version`) where they do not parse.
    pub fn parse_args() -> Cli {
        Self::try_parse_args(std::env::args_os()).unwrap_or_else(|e| e.exit())
    }

    /// Runs the parsed command (what the binary does after parsing).
    pub fn run(self) -> filum_core::Result<()> {
        match self.command {
            Command::Simulate(a) => commands::simulate::run(a),
            Command::Merge(a) => commands::merge::run(a),
            Command::Fibers(a) => commands::fibers::run(a),
            Command::Tabulate(a) => commands::tabulate::run(a),
            Command::Info(a) => commands::info::run(a),
            Command::Check(a) => commands::check::run(a),
            Command::Slice(a) => commands::slice::run(a),
            Command::Sample(a) => commands::sample::run(a),
            Command::Eval(a) => commands::eval::run(a),
            Command::Sh(a) => commands::sh::run(a),
            Command::Fit(a) => commands::fit::run(a),
            Command::Compare(a) => commands::compare::run(a),
            Command::Export(a) => commands::export::run(a),
            Command::Demo(a) => commands::demo::run(a),
            Command::Report(a) => commands::report::run(a),
            Command::Render(a) => commands::render::run_cmd(a),
            Command::Scenes(a) => commands::scenes::run(a),
            Command::Dos(a) => commands::dos::run(a),
            Command::Dataset(a) => commands::dataset::run(a),
            Command::Bench(a) => commands::bench::run(a),
            Command::Completions(a) => commands::completions::run(a),
        }
    }
}

/// Why [`run_json`] returned no report.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The arguments do not parse (an unknown option, a missing or malformed value): clap's
    /// message, with its kind so that a binding can tell an unknown option from a bad value.
    #[error("{message}")]
    Usage {
        /// clap's message, without its usage footer.
        message: String,
        /// What kind of mistake it is.
        kind: clap::error::ErrorKind,
    },
    /// The command ran and failed: the same error the binary prints.
    #[error(transparent)]
    Failed(#[from] filum_core::Error),
    /// The command succeeded but printed no JSON report (it has no `--json`), or printed
    /// something that is not one JSON object.
    #[error("{0}")]
    NoReport(String),
}

/// Runs `filum ARGS... --json` in this process and returns its report: what the binary prints
/// on stdout, parsed. `args` leave out the program name (`["check", "t.filum"]`); `--json` is
/// added when missing. Progress still goes to stderr. The command's own stdout is captured on
/// this thread only, so callers on other threads may run commands at the same time.
pub fn run_json<S: AsRef<str>>(args: &[S]) -> Result<serde_json::Value, RunError> {
    let mut argv: Vec<String> = std::iter::once("filum".to_string())
        .chain(args.iter().map(|a| a.as_ref().to_string()))
        .collect();
    if !argv.iter().any(|a| a == "--json") {
        argv.push("--json".to_string());
    }
    let cli = Cli::try_parse_args(&argv).map_err(|e| RunError::Usage {
        message: usage_message(&e),
        kind: e.kind(),
    })?;
    let (result, text) = out::capture(|| cli.run());
    result?;
    serde_json::from_str(&text).map_err(|e| {
        RunError::NoReport(format!(
            "`filum {}` printed no JSON report ({e})",
            args.first().map(|a| a.as_ref()).unwrap_or("")
        ))
    })
}

/// clap's message on one line, without "Usage:" and the help hint that only a shell user can
/// follow.
fn usage_message(e: &clap::Error) -> String {
    let text = e.render().to_string();
    let first = text
        .lines()
        .take_while(|l| !l.trim_start().starts_with("Usage:"))
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ");
    first.trim_start_matches("error: ").to_string()
}

/// The built definition of the command at `path` (`[]`: the top level, `["dos", "study"]`:
/// a nested one); `None` for an unknown name.
fn command_at(path: &[&str]) -> Option<clap::Command> {
    let mut cmd = Cli::grammar();
    cmd.build();
    let mut c = cmd;
    for name in path {
        c = c.find_subcommand(name)?.clone();
    }
    Some(c)
}

/// The long help of a subcommand (`["dos", "study"]` for a nested one), as `filum CMD --help`
/// prints it; `None` for an unknown name.
pub fn help(path: &[&str]) -> Option<String> {
    Some(command_at(path)?.render_long_help().to_string())
}

/// The names of the subcommands under `path` (`[]` for the top level) that print a report:
/// `help` and `completions` (a shell script) are left out.
pub fn subcommands(path: &[&str]) -> Option<Vec<String>> {
    let c = command_at(path)?;
    Some(
        c.get_subcommands()
            .filter(|s| !matches!(s.get_name(), "help" | "completions"))
            .map(|s| s.get_name().to_string())
            .collect(),
    )
}

/// One argument of a command, as a binding needs it to build a command line.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OptionInfo {
    /// Its name as a keyword (`theta_i` for `--theta-i`, `n` for `-n`).
    pub name: String,
    /// What goes on the command line (`--theta-i`, `-n`); empty for a positional argument.
    pub flag: String,
    /// Whether it takes a value (false for a switch such as `--json`).
    pub takes_value: bool,
    /// Whether it may be given several times (each value its own `--flag V`).
    pub repeated: bool,
}

/// The arguments of the command at `path`: positional ones first, in order, then the
/// options; `None` for an unknown name. A binding uses it to turn keyword arguments into
/// flags and to refuse unknown ones before running anything.
pub fn options(path: &[&str]) -> Option<Vec<OptionInfo>> {
    use clap::ArgAction;
    let c = command_at(path)?;
    let mut out: Vec<OptionInfo> = c
        .get_positionals()
        .map(|a| OptionInfo {
            name: a.get_id().to_string(),
            flag: String::new(),
            takes_value: true,
            repeated: matches!(a.get_action(), ArgAction::Append),
        })
        .collect();
    for a in c.get_arguments().filter(|a| !a.is_positional()) {
        let flag = match (a.get_long(), a.get_short()) {
            (Some(l), _) => format!("--{l}"),
            (None, Some(s)) => format!("-{s}"),
            (None, None) => continue,
        };
        let name = flag.trim_start_matches('-').replace('-', "_");
        if name == "help" || name == "version" {
            continue;
        }
        out.push(OptionInfo {
            name,
            flag,
            takes_value: a.get_action().takes_values(),
            repeated: matches!(a.get_action(), ArgAction::Append),
        });
    }
    Some(out)
}
