//! Progress bars on stderr (hidden when stderr is not a terminal or `--quiet` is given).

use std::io::IsTerminal;

use indicatif::{ProgressBar, ProgressStyle};

/// A bar of `len` steps with a message; `quiet` hides it.
pub fn bar(len: u64, msg: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} {per_sec} ETA {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// A bar over `paths` Monte Carlo paths, showing paths per second and the time left.
pub fn paths_bar(paths: u64, msg: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let pb = ProgressBar::new(paths);
    pb.set_style(
        ProgressStyle::with_template(
            "{msg:>12} [{bar:40}] {human_pos}/{human_len} paths, {per_sec}, ETA {eta}",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    pb.set_message(msg.to_string());
    pb
}

/// Restarts `bar` for the next pass of a long job (a round towards a target noise, the next
/// table of a dataset) over `paths` paths. Where stderr is not a terminal (a log file, a
/// cluster job's output) the bar cannot draw, so the pass is told as one line instead, and an
/// hour-long run still says where it is; `quiet` keeps both silent.
pub fn restart(bar: &ProgressBar, msg: &str, paths: u64, quiet: bool) {
    bar.set_length(paths);
    bar.set_position(0);
    bar.set_message(msg.to_string());
    if !quiet && !std::io::stderr().is_terminal() {
        eprintln!("filum: {msg}: {paths} paths");
    }
}
