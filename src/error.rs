//! One error type for the whole crate. Every variant names what was wrong and where, so that the
//! CLI can print it as a single line; [`Error::exit_code`] maps it to the exit status of
//! `INTERFACE.md` (2 = bad input).

use std::path::PathBuf;

/// Errors of the twin. Input errors (files, values, flags) are all exit status 2.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The URDF text is not valid URDF XML (urdf-rs rejected it).
    #[error("malformed URDF {origin}: {message}")]
    UrdfParse { origin: String, message: String },
    /// The URDF parsed, but its kinematic tree is not a usable 6-revolute-joint serial arm.
    #[error("unsupported kinematic chain in {origin}: {message}")]
    Chain { origin: String, message: String },
    /// A joint value handed in from outside is NaN, infinite or outside the joint's limits.
    #[error("joint {joint} ({name}): {message}")]
    JointValue {
        /// 1-based joint number, as in the thesis' tables.
        joint: usize,
        name: String,
        message: String,
    },
    /// A value given on the command line or in a file is not acceptable.
    #[error("invalid {what}: {message}")]
    Invalid { what: String, message: String },
    /// A scenario file (or built-in) is malformed or describes an impossible scene.
    #[error("scenario {file}: {field}: {message}")]
    Scenario {
        /// The file (or `scenarios/NAME.toml` for a built-in).
        file: String,
        /// The offending field, e.g. `obstacles[2] ('shelf').box.size[1]`, or the line and key.
        field: String,
        message: String,
    },
    /// A geometric computation had no valid answer for the given input.
    #[error("{0}")]
    Geometry(String),
    /// The off-screen renderer could not start or draw: no graphics adapter, or a wgpu error.
    #[error("render: {0}")]
    Render(String),
}

impl Error {
    /// Exit status for the CLI: every variant of this enum is bad input (2).
    pub fn exit_code(&self) -> i32 {
        2
    }

    /// An [`Error::Invalid`] naming `what` and the problem.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }
}

/// Crate-wide result alias.
pub type Result<T> = std::result::Result<T, Error>;
