//! Standard output that never panics. `std`'s `println!` panics when stdout is a closed pipe
//! (`filum check t.filum | (exec 0<&-; true)`) or a full device (`> /dev/full`); filum's
//! `println!` (see `main.rs`) comes here, and a failed write ends the process with one line
//! naming the problem and exit status 2, as for any other unusable output.

use std::io::Write;

/// Writes `args` (and a newline) to stdout, or exits on failure.
pub fn write(args: std::fmt::Arguments<'_>, newline: bool) {
    let mut o = std::io::stdout().lock();
    let r = o
        .write_fmt(args)
        .and_then(|_| if newline { o.write_all(b"\n") } else { Ok(()) })
        .and_then(|_| o.flush());
    if let Err(e) = r {
        eprintln!("filum: error: cannot write to standard output: {e}");
        std::process::exit(2);
    }
}
