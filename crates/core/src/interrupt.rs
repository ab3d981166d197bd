//! The process's interrupt state: set by the binary's signal handler (SIGINT, SIGTERM), read
//! by long loops that stop early and by atomic writes that then refuse to commit, so an
//! interrupted command leaves neither a temporary file nor a file under the output name.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};

static REQUESTED: AtomicBool = AtomicBool::new(false);
static SIGNAL: AtomicI32 = AtomicI32::new(0);
static WRITE_AFTER: AtomicBool = AtomicBool::new(false);

/// The flag long loops poll (true once a stop was asked for).
pub fn flag() -> &'static AtomicBool {
    &REQUESTED
}

/// Records a stop request from signal `sig`. Async-signal-safe (two atomic stores).
pub fn request(sig: i32) {
    SIGNAL.store(sig, Ordering::SeqCst);
    REQUESTED.store(true, Ordering::SeqCst);
}

/// Forgets any stop request and lets writes be refused again after one: for a host that
/// handles an interrupt itself and then runs more work in the same process (the Python
/// package raises `KeyboardInterrupt` and may be called again).
pub fn clear() {
    REQUESTED.store(false, Ordering::SeqCst);
    SIGNAL.store(0, Ordering::SeqCst);
    WRITE_AFTER.store(false, Ordering::SeqCst);
}

/// Whether a stop was asked for.
pub fn requested() -> bool {
    REQUESTED.load(Ordering::SeqCst)
}

/// The exit status shells expect of a process ended by the signal: 128 + its number (130
/// for SIGINT, 143 for SIGTERM); 130 when none was recorded.
pub fn exit_code() -> i32 {
    match SIGNAL.load(Ordering::SeqCst) {
        s if s > 0 => 128 + s,
        _ => 130,
    }
}

/// Lets atomic writes commit after an interrupt: for commands whose partial result is
/// meant to be kept (a render writes the image of its completed passes).
pub fn keep_writes_after_interrupt() {
    WRITE_AFTER.store(true, Ordering::SeqCst);
}

/// Whether writes commit after a stop request ([`keep_writes_after_interrupt`]).
pub fn writes_kept() -> bool {
    WRITE_AFTER.load(Ordering::SeqCst)
}

/// An error if a stop was asked for and writes are not to be kept: called by atomic writes
/// just before the rename, so nothing appears under the output name.
pub fn check_before_commit(path: &std::path::Path) -> crate::Result<()> {
    if requested() && !WRITE_AFTER.load(Ordering::SeqCst) {
        return Err(crate::Error::Interrupted(format!(
            "{} not written",
            path.display()
        )));
    }
    Ok(())
}
