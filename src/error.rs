//! One error type for the whole crate. Every variant names what was wrong and where, so that the
//! CLI can print it as a single line; [`Error::exit_code`] maps it to the exit status of `twin`:
//!
//! | status | meaning | variants |
//! |---|---|---|
//! | 0 | success | |
//! | 1 | the task failed (a run or a seed of `validate` did not succeed) | (not an error) |
//! | 2 | bad input: a file, a value, a flag, a scenario, a URDF, a joint value; also no graphics adapter for `--frames` | [`Io`](Error::Io), [`UrdfParse`](Error::UrdfParse), [`Chain`](Error::Chain), [`JointValue`](Error::JointValue), [`Invalid`](Error::Invalid), [`Scenario`](Error::Scenario), [`Geometry`](Error::Geometry), [`Render`](Error::Render) |
//! | 3 | a failure that is not the input's fault: writing output, serialising our own output, a render failing mid-run, a numerical or internal failure | [`Write`](Error::Write), [`Serialize`](Error::Serialize), [`RenderFailed`](Error::RenderFailed), [`Internal`](Error::Internal) |
//!
//! Command-line syntax errors (an unknown flag, a bad enum value) are clap's and exit 2 too.

use std::path::PathBuf;

/// Errors of the twin. Each variant's documentation gives its exit status (see the module docs).
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A file could not be read ("cannot read PATH"), is larger than its limit or is not UTF-8
    /// text ([`crate::input::read_text`]). Exit status 2.
    #[error("cannot read {}: {source}", plain_path(path))]
    Io {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// An output file or folder could not be created or written ("cannot write PATH"). Exit
    /// status 3.
    #[error("cannot write {}: {source}", plain_path(path))]
    Write {
        /// The file or folder.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The URDF text is not valid URDF XML (urdf-rs rejected it). Exit status 2.
    #[error("malformed URDF {origin}: {message}")]
    UrdfParse {
        /// The file (or `<string>`).
        origin: String,
        /// urdf-rs's message.
        message: String,
    },
    /// The URDF parsed, but its kinematic tree is not a usable 6-revolute-joint serial arm.
    /// Exit status 2.
    #[error("unsupported kinematic chain in {origin}: {message}")]
    Chain {
        /// The file (or `<string>`).
        origin: String,
        /// What is wrong with the tree.
        message: String,
    },
    /// A joint value handed in from outside is NaN, infinite or outside the joint's limits.
    /// Exit status 2.
    #[error("joint {joint} ({name}): {message}")]
    JointValue {
        /// 1-based joint number, as in the thesis' tables.
        joint: usize,
        /// The joint's URDF name.
        name: String,
        /// What is wrong with the value.
        message: String,
    },
    /// A value given on the command line or in a file is not acceptable. Exit status 2.
    #[error("invalid {what}: {message}")]
    Invalid {
        /// The value: a flag, a settings key, a field.
        what: String,
        /// What is wrong with it.
        message: String,
    },
    /// A scenario file (or built-in) is malformed or describes an impossible scene. Exit
    /// status 2.
    #[error("scenario {file}: {field}: {message}")]
    Scenario {
        /// The file (or `scenarios/NAME.toml` for a built-in).
        file: String,
        /// The offending field, e.g. `obstacles[2] ('shelf').box.size[1]`, or the line and key.
        field: String,
        /// What is wrong with it.
        message: String,
    },
    /// A geometric computation had no valid answer for the given input (a degenerate or
    /// unsupported robot or scene). Exit status 2.
    #[error("{0}")]
    Geometry(String),
    /// The off-screen renderer cannot start: no graphics adapter, no device, or a wgpu error
    /// while building its targets and pipelines (before the run). Exit status 2: the machine
    /// needs a driver (the message names the packages).
    #[error("render: {0}")]
    Render(String),
    /// The renderer failed after it had started: the device was lost or a draw, read-back or
    /// PNG encoding failed mid-run. Exit status 3.
    #[error("render failed: {0}")]
    RenderFailed(String),
    /// Our own output (a summary, a report, a workspace, the settings) could not be serialised.
    /// Exit status 3.
    #[error("cannot serialize {what}: {message}")]
    Serialize {
        /// The output.
        what: String,
        /// The serialiser's message.
        message: String,
    },
    /// A numerical or internal failure that the input did not cause (a bug, or the operating
    /// system refusing a thread). Exit status 3.
    #[error("internal error: {0}")]
    Internal(String),
}

impl Error {
    /// Exit status for the CLI: 2 for bad input, 3 for a failure that is not the input's fault
    /// (see the module docs).
    pub fn exit_code(&self) -> i32 {
        match self {
            Error::Io { .. }
            | Error::UrdfParse { .. }
            | Error::Chain { .. }
            | Error::JointValue { .. }
            | Error::Invalid { .. }
            | Error::Scenario { .. }
            | Error::Geometry(_)
            | Error::Render(_) => 2,
            Error::Write { .. }
            | Error::RenderFailed(_)
            | Error::Serialize { .. }
            | Error::Internal(_) => 3,
        }
    }

    /// An [`Error::Invalid`] naming `what` and the problem.
    pub fn invalid(what: impl Into<String>, message: impl Into<String>) -> Self {
        Error::Invalid {
            what: what.into(),
            message: message.into(),
        }
    }

    /// An [`Error::Write`] of `path`.
    pub fn write(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Write {
            path: path.into(),
            source,
        }
    }

    /// An [`Error::Serialize`] of `what` (e.g. `summary`), with the serialiser's message.
    pub fn serialize(what: impl Into<String>, error: impl std::fmt::Display) -> Self {
        Error::Serialize {
            what: what.into(),
            message: error.to_string(),
        }
    }
}

/// A path for a message: [`plain`] applied to its display form (a file named with a newline).
fn plain_path(path: &std::path::Path) -> String {
    plain(&path.display().to_string())
}

/// `text` with every control character (a newline, a carriage return, NUL, …) written as its
/// escape (`\n`, `\r`, `\0`, `\u{e}`): a message that quotes the user's input, a name, a cell or
/// a parser's complaint about a stray byte, stays one plain line on stderr.
pub fn plain(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
    }
    out
}

/// Crate-wide result alias.
pub type Result<T> = std::result::Result<T, Error>;
