//! The one error type of `fleet-credentials`: every step (checking the flags, making
//! certificates, reading an earlier fleet, writing files) reports through it, so the command
//! prints one line that names the flag, file or role at fault.

use std::path::PathBuf;

/// Why credentials could not be generated or written.
#[derive(Debug, thiserror::Error)]
pub enum CredentialsError {
    #[error("--robots: {0}")]
    Robots(String),
    #[error("{flag} {endpoint}: {reason}")]
    Endpoint {
        flag: &'static str,
        endpoint: String,
        reason: String,
    },
    #[error("{flag}: {reason}")]
    Missing { flag: &'static str, reason: String },
    #[error("{}: already exists; give --force to overwrite it (every machine then needs its new file)", .0.display())]
    Exists(PathBuf),
    #[error("{}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("certificate of `{who}`: {reason}")]
    Certificate { who: String, reason: String },
    #[error("--rotate {robot}: {reason}")]
    Rotate { robot: String, reason: String },
}
