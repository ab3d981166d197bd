//! Errors shared by every filum crate.
//!
//! Two kinds matter to a user: bad input (a damaged file, a value out of range: exit status 2)
//! and everything else (an I/O failure, an internal one: exit status 1); an interrupt exits
//! with 128 + the signal. Messages name the file, field or value
//! at fault, so that the CLI can print them as they are.

use std::path::{Path, PathBuf};

/// A filum error. `Input` is the user's to fix; `Io` is the system's.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// Bad input: a malformed or damaged file, an invalid parameter.
    #[error("{0}")]
    Input(String),
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file involved.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// The user interrupted the work (Ctrl-C); nothing was written.
    #[error("interrupted: {0}")]
    Interrupted(String),
    /// filum itself or the system failed (a thread pool that cannot start): not the input's
    /// fault.
    #[error("{0}")]
    Internal(String),
}

impl Error {
    /// A bad-input error with a message.
    pub fn input(msg: impl Into<String>) -> Self {
        Error::Input(msg.into())
    }

    /// A bad-input error about a file.
    pub fn bad_file(path: &Path, msg: impl std::fmt::Display) -> Self {
        Error::Input(format!("{}: {msg}", path.display()))
    }

    /// An I/O error about a file.
    pub fn io(path: &Path, source: std::io::Error) -> Self {
        Error::Io {
            path: path.to_path_buf(),
            source,
        }
    }

    /// The process exit status docs/conventions.md asks for: 2 for bad input, 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Input(_) => 2,
            // A path the user gave that cannot be one (missing, a folder, a loop of links,
            // unreadable, read-only, not UTF-8 text) is bad input; a failing disk or device
            // (full, broken) is not.
            Error::Io { source, .. } if is_path_error(source) => 2,
            Error::Io { .. } | Error::Internal(_) => 1,
            // 128 + the signal, as shells report a process ended by it (130 Ctrl-C, 143 SIGTERM).
            Error::Interrupted(_) => crate::interrupt::exit_code(),
        }
    }
}

fn is_path_error(e: &std::io::Error) -> bool {
    use std::io::ErrorKind::*;
    const ELOOP: i32 = 40;
    matches!(
        e.kind(),
        NotFound
            | PermissionDenied
            | IsADirectory
            | NotADirectory
            | ReadOnlyFilesystem
            | InvalidFilename
            | InvalidData
    ) || (cfg!(target_os = "linux") && e.raw_os_error() == Some(ELOOP))
}

/// Result with filum's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
