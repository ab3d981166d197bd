//! One module per subcommand, plus the helpers they share.

pub mod bench;
pub mod check;
pub mod compare;
pub mod completions;
pub mod dataset;
pub mod demo;
pub mod dos;
pub mod eval;
pub mod export;
pub mod fibers;
pub mod fit;
pub mod info;
pub mod merge;
pub mod render;
pub mod render_compare;
pub mod report;
pub mod sample;
pub mod scenes;
pub mod sh;
pub mod simulate;
pub mod slice;
pub mod tabulate;

use filum_core::{Error, Result};

/// `--json` and `--quiet`: how a command with progress prints.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Print {
    /// Print one JSON object with every figure on stdout (progress still goes to stderr).
    #[arg(long)]
    pub json: bool,
    /// No progress on stderr.
    #[arg(long, short)]
    pub quiet: bool,
}

impl Print {
    /// Whether progress stays hidden: `--quiet` only. `--json` owns stdout, and progress is on
    /// stderr, so an hour-long `dataset make --json > report.json` still says where it is.
    pub fn hide_progress(self) -> bool {
        self.quiet
    }
}

/// `--json`: how a command without progress prints.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Json {
    /// Print one JSON object with every figure on stdout.
    #[arg(long)]
    pub json: bool,
}

/// The arguments of a command that reads one filum file and prints what it finds (`filum
/// check`, `filum info`).
#[derive(clap::Args, Debug)]
pub struct OneFile {
    /// The file: a table (`filum info` also reads models, shards and recolourable records).
    pub file: std::path::PathBuf,
    #[command(flatten)]
    pub print: Json,
}

/// The arguments of a command that lists filum's built-ins or shows one (`filum fibers`,
/// `filum scenes`).
#[derive(clap::Args, Debug)]
pub struct Show {
    /// A built-in name or a file: show (and check) that one.
    pub name: Option<String>,
    /// Print it as TOML (a built-in's own file, with its comments), a starting point for your
    /// own.
    #[arg(long)]
    pub toml: bool,
    #[command(flatten)]
    pub print: Json,
}

/// Prints a command's report: the JSON object with `--json`, else `summary`'s text.
pub fn emit<T: serde::Serialize>(r: &T, json: bool, summary: impl FnOnce(&T)) -> Result<()> {
    if json {
        print_report(r);
    } else {
        summary(r);
    }
    Ok(())
}

/// Prints a command's typed report as one JSON object on stdout.
pub fn print_report<T: serde::Serialize>(r: &T) {
    println!(
        "{}",
        serde_json::to_string_pretty(r).expect("a report serialises")
    );
}

/// Parses "a,b,c" into three numbers (one number is repeated).
pub fn parse_rgb(s: &str) -> std::result::Result<[f64; 3], String> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("{t:?} is not a number"))
        })
        .collect::<std::result::Result<_, _>>()?;
    match v.as_slice() {
        [x] => Ok([*x; 3]),
        [r, g, b] => Ok([*r, *g, *b]),
        _ => Err(format!(
            "expected one value or three (r,g,b), got {}",
            v.len()
        )),
    }
}

/// `--theta-i` and `--phi-i`: one incoming direction, degrees.
#[derive(clap::Args, Debug, Clone, Copy)]
pub struct Incoming {
    /// Incoming theta, degrees from the fiber axis.
    #[arg(long)]
    pub theta_i: f64,
    /// Incoming phi, degrees.
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub phi_i: f64,
}

impl Incoming {
    /// The direction, checked ([`incoming_dir`]).
    pub fn dir(self) -> Result<filum_core::Dir> {
        incoming_dir(self.theta_i, self.phi_i)
    }
}

/// Checks an incoming direction given in degrees ([`filum_core::Dir::incoming_degrees`]),
/// its errors told with the flags of [`Incoming`].
pub fn incoming_dir(theta_deg: f64, phi_deg: f64) -> Result<filum_core::Dir> {
    filum_core::Dir::incoming_degrees(theta_deg, phi_deg).map_err(|e| {
        retell(e, |p| match p {
            "theta_i" => Some("--theta-i".into()),
            "phi_i" => Some("--phi-i".into()),
            _ => None,
        })
    })
}

/// A library error whose message starts with a parameter name (`eta = 0.9: ...`,
/// `epsilon[0] = ...`), retold with the flag that gives it to the command at `path`
/// (`--eta 0.9: ...`): the flag is looked up in the command's own grammar (the argument whose
/// id is the parameter's name), so the two cannot drift apart. Other errors, and parameters the
/// command has no flag for, pass unchanged.
pub fn flag_error(e: Error, path: &[&str]) -> Error {
    retell(e, |param| {
        let cmd = crate::command_at(path)?;
        let arg = cmd.get_arguments().find(|a| a.get_id() == param)?;
        match (arg.get_long(), arg.get_short()) {
            (Some(l), _) => Some(format!("--{l}")),
            (None, Some(c)) => Some(format!("-{c}")),
            (None, None) => None,
        }
    })
}

/// `e` with its leading `param = ` (or `param[i] = `) replaced by `flag ` (`flag[i] `), and
/// every parameter quoted in backticks further on (a hint: "use a coarser `res`") by its flag,
/// where `flag_of(param)` names one.
fn retell(e: Error, flag_of: impl Fn(&str) -> Option<String>) -> Error {
    let Error::Input(msg) = &e else {
        return e;
    };
    let is_name = |s: &str| {
        !s.is_empty()
            && s.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_')
    };
    let (mut out, mut rest) = (String::new(), msg.as_str());
    if let Some((lhs, tail)) = msg.split_once(" = ") {
        let base = lhs.split('[').next().unwrap_or(lhs);
        if let Some(flag) = is_name(base).then(|| flag_of(base)).flatten() {
            out = format!("{flag}{} ", &lhs[base.len()..]);
            rest = tail;
        }
    }
    // Backticked names: split on the ticks, so odd pieces are quoted (but for a last one
    // whose tick is not closed).
    let pieces: Vec<&str> = rest.split('`').collect();
    for (i, piece) in pieces.iter().enumerate() {
        let quoted = i % 2 == 1 && i + 1 < pieces.len();
        match quoted.then(|| is_name(piece).then(|| flag_of(piece)).flatten()) {
            Some(Some(flag)) => out.push_str(&flag),
            Some(None) => {
                out.push('`');
                out.push_str(piece);
                out.push('`');
            }
            None if i % 2 == 1 => {
                out.push('`');
                out.push_str(piece);
            }
            None => out.push_str(piece),
        }
    }
    if out == *msg {
        e
    } else {
        Error::input(out)
    }
}

/// Refuses, before any work, an output that names one of the command's inputs or another of
/// its outputs; outputs are `(flag, path)`.
pub fn refuse_clobber(
    inputs: &[&std::path::Path],
    outputs: &[(&str, &std::path::Path)],
) -> Result<()> {
    filum_core::output::refuse_clobber(inputs, outputs).map_err(|e| {
        retell(e, |p| {
            outputs.iter().any(|(f, _)| *f == p).then(|| p.to_string())
        })
    })
}

pub use filum_core::output::check_memory;

/// An optional error figure for text output: the value, or why there is none (an edge band
/// with no cell of the grid, or no energy of the reference, has no `edge_nrmse`).
pub fn show_band(v: Option<f64>) -> String {
    v.map_or_else(
        || "n/a (no reference energy in the band)".into(),
        |x| format!("{x:.4}"),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn retold(msg: &str, path: &[&str]) -> String {
        flag_error(Error::input(msg), path).to_string()
    }

    #[test]
    fn library_parameters_are_retold_with_the_commands_own_flags() {
        assert_eq!(
            retold("samples = 1: too few", &["simulate"]),
            "--samples 1: too few"
        );
        assert_eq!(retold("output = t: no", &["simulate"]), "--output t: no");
        assert_eq!(
            retold("target_noise = 2: no", &["simulate"]),
            "--target-noise 2: no"
        );
        // An index stays with its flag; a renamed flag is found by its id.
        assert_eq!(
            retold("epsilon[0] = -1: no", &["dos", "recolour"]),
            "--epsilon[0] -1: no"
        );
        assert_eq!(
            retold("alpha_deg = 99: no", &["tabulate"]),
            "--alpha 99: no"
        );
        // A parameter the command has no flag for, or gives by position, is left as it is.
        assert_eq!(retold("eta = 0.5: no", &["simulate"]), "eta = 0.5: no");
        assert_eq!(
            retold("anchors = a, b: no", &["dos", "interpolate"]),
            "anchors = a, b: no"
        );
        assert_eq!(
            retold("no parameter here", &["simulate"]),
            "no parameter here"
        );
        // Parameters quoted in a hint are retold too; other quoted words and an unclosed
        // tick stay as they are.
        assert_eq!(
            retold(
                "res = 0.5: too big: use a coarser `res` or `shard`; see `filum merge`",
                &["simulate"]
            ),
            "--res 0.5: too big: use a coarser --res or --shard; see `filum merge`"
        );
        assert_eq!(
            retold(
                "needs 9 GB: fewer `length_bins`, `eta` or `res",
                &["simulate"]
            ),
            "needs 9 GB: fewer --length-bins, `eta` or `res"
        );
    }
}
