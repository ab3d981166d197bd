//! Progress bars on stderr (hidden when stderr is not a terminal or `--quiet` is given).

use std::io::IsTerminal;

use std::fmt::Write;

use indicatif::{ProgressBar, ProgressState, ProgressStyle};

/// A bar of `len` steps with a message; `quiet` hides it.
pub fn bar(len: u64, msg: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    // Built, not set: `set_message` would draw a bar whose length is not known yet (a full bar
    // of "0/0" where a caller sets the length later).
    ProgressBar::new(len)
        .with_style(
            ProgressStyle::with_template("{msg:>12} [{bar:40}] {pos}/{len} {rate} ETA {eta}")
                .expect("valid template")
                .with_key("rate", |s: &ProgressState, w: &mut dyn Write| {
                    let _ = write!(w, "{:.2}/s", s.per_sec());
                })
                .progress_chars("=> "),
        )
        .with_message(msg.to_string())
}

/// A bar over `paths` Monte Carlo paths, showing paths per second and the time left.
pub fn paths_bar(paths: u64, msg: &str, quiet: bool) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    ProgressBar::new(paths)
        .with_style(
            ProgressStyle::with_template(
                "{msg:>12} [{bar:40}] {human_pos}/{human_len} paths, {rate}, ETA {eta}",
            )
            .expect("valid template")
            // In the unit `filum simulate` and its bench report speeds in.
            .with_key("rate", |s: &ProgressState, w: &mut dyn Write| {
                let _ = write!(w, "{:.2} M/s", s.per_sec() / 1e6);
            })
            .progress_chars("=> "),
        )
        .with_message(msg.to_string())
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
