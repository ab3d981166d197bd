//! Standard output that never panics. `std`'s `println!` panics when stdout is a closed pipe
//! (`filum fibers | head -1`) or a full device (`> /dev/full`); filum's `println!` (see
//! `lib.rs`) comes here. A reader that closed the pipe wanted no more, so filum then stops
//! quietly with status 0, as ripgrep does (Rust ignores SIGPIPE, which would end a C tool
//! silently); any other failed write ends the process with one line naming the problem and
//! exit status 2, as for any other unusable output.
//!
//! A caller in the same process ([`crate::run_json`]) may instead capture what a command
//! prints, on its own thread, to read the report without a pipe.

use std::cell::RefCell;
use std::io::Write;

thread_local! {
    static CAPTURE: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Runs `f` with this thread's stdout captured; returns its result and what it printed.
pub fn capture<T>(f: impl FnOnce() -> T) -> (T, String) {
    let outer = CAPTURE.with(|c| c.replace(Some(String::new())));
    let r = f();
    let text = CAPTURE.with(|c| c.replace(outer)).unwrap_or_default();
    (r, text)
}

/// Writes `args` (and a newline) to stdout, or exits on failure.
pub fn write(args: std::fmt::Arguments<'_>, newline: bool) {
    let captured = CAPTURE.with(|c| match c.borrow_mut().as_mut() {
        Some(s) => {
            use std::fmt::Write as _;
            // Writing into a String cannot fail.
            let _ = s.write_fmt(args);
            if newline {
                s.push('\n');
            }
            true
        }
        None => false,
    });
    if captured {
        return;
    }
    let mut o = std::io::stdout().lock();
    let r = o
        .write_fmt(args)
        .and_then(|_| if newline { o.write_all(b"\n") } else { Ok(()) })
        .and_then(|_| o.flush());
    if let Err(e) = r {
        if e.kind() == std::io::ErrorKind::BrokenPipe {
            std::process::exit(0);
        }
        eprintln!("filum: error: cannot write to standard output: {e}");
        std::process::exit(2);
    }
}
