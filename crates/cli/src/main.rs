//! `filum`: the command-line tool over the filum crates. One subcommand per pipeline stage;
//! every subcommand reads and writes the files named on its command line, shows progress on
//! stderr, and with `--json` prints one JSON object with every figure it computed on stdout.
//! Bad input exits with status 2 and a message naming the file, field or value at fault.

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
mod plot;
mod progress;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

/// Data-driven appearance of textile fibers: simulate, analyse, compress, recolour, render.
#[derive(Parser)]
#[command(name = "filum", version, about, long_about = None, propagate_version = true)]
struct Cli {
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
    Dos(commands::dos::Cmd),
    /// Run the pipeline on the built-in fibers and write its results into a folder.
    Demo(commands::demo::Args),
    /// One static HTML page (no server, no network) from what `filum demo` wrote.
    Report(commands::report::Args),
}

/// One handler for every command: the first SIGINT or SIGTERM asks the work to stop (long
/// loops poll `filum_core::interrupt`, atomic writes refuse to commit, so nothing is left
/// behind); a second one ends the process at once with 128 + the signal.
fn install_signal_handlers() {
    use signal_hook::consts::{SIGINT, SIGTERM};
    for sig in [SIGINT, SIGTERM] {
        // SAFETY: the action is async-signal-safe: atomic loads and stores, and `_exit`.
        let r = unsafe {
            signal_hook::low_level::register(sig, move || {
                if filum_core::interrupt::requested() {
                    signal_hook::low_level::exit(128 + sig);
                }
                filum_core::interrupt::request(sig);
            })
        };
        if let Err(e) = r {
            eprintln!("filum: warning: no handler for signal {sig}: {e}");
        }
    }
}

fn main() -> ExitCode {
    // File names are reported in JSON, which holds only Unicode: refuse a name that is not
    // UTF-8 here, once, rather than fail (or write a lossy name) after the work.
    if let Some((k, a)) = std::env::args_os()
        .enumerate()
        .skip(1)
        .find(|(_, a)| a.to_str().is_none())
    {
        eprintln!(
            "filum: error: argument {k} ({}) is not valid UTF-8: filum reports file names in its output; rename the file",
            a.to_string_lossy()
        );
        return ExitCode::from(2);
    }
    install_signal_handlers();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Simulate(a) => commands::simulate::run(a),
        Command::Merge(a) => commands::merge::run(a),
        Command::Fibers(a) => commands::fibers::run(a),
        Command::Tabulate(a) => commands::tabulate::run(a),
        Command::Info(a) => commands::info::run(a),
        Command::Check(a) => commands::check::run(a),
        Command::Slice(a) => commands::slice::run(a),
        Command::Sample(a) => commands::sample::run(a),
        Command::Sh(a) => commands::sh::run(a),
        Command::Fit(a) => commands::fit::run(a),
        Command::Compare(a) => commands::compare::run(a),
        Command::Export(a) => commands::export::run(a),
        Command::Demo(a) => commands::demo::run(a),
        Command::Report(a) => commands::report::run(a),
        Command::Render(a) => commands::render::run_cmd(a),
        Command::Scenes(a) => commands::scenes::run(a),
        Command::Dos(a) => commands::dos::run(a),
        Command::Bench(a) => commands::bench::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("filum: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
