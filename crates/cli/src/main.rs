//! `filum`: the command-line tool over the filum crates. One subcommand per pipeline stage;
//! every subcommand reads and writes the files named on its command line, shows progress on
//! stderr, and with `--json` prints one JSON object with every figure it computed on stdout.
//! Bad input exits with status 2 and a message naming the file, field or value at fault.
//! The grammar and the handlers live in the library (`filum_cli`); this file owns only what a
//! process owns: its arguments, its signals and its exit status.

use filum_cli::Cli;
use std::process::ExitCode;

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
    let result = Cli::parse_args().run();
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("filum: error: {e}");
            ExitCode::from(e.exit_code() as u8)
        }
    }
}
