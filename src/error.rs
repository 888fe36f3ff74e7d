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

/// `text` with every decimal number of more than [`LONG_NUMBER`] characters written in
/// scientific notation: Rust prints an `f64` without an exponent, so an error quoting
/// `--set planner.d_security=1e300` or a scenario's `radius = 1e300` carried a number of 301
/// digits. A number counts when it is a run of digits and at most one point that is not part
/// of a word or a path (no letter, digit, `_`, `/` or `\\` beside it) and parses as a finite
/// `f64`; everything else is kept as it is (a seed has at most 20 digits).
pub fn short_numbers(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let word = |c: char| c.is_alphanumeric() || matches!(c, '_' | '/' | '\\');
    let mut out = String::with_capacity(text.len());
    let numeric = |c: char| c.is_ascii_digit() || c == '.';
    let mut i = 0;
    while i < chars.len() {
        if !chars[i].is_ascii_digit() || (i > 0 && (word(chars[i - 1]) || chars[i - 1] == '.')) {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let mut j = i;
        while j < chars.len() && numeric(chars[j]) {
            j += 1;
        }
        // A sentence's full stop after the number is not part of it.
        let mut end = j;
        while end > i && chars[end - 1] == '.' {
            end -= 1;
        }
        let run: String = chars[i..end].iter().collect();
        let free = j == chars.len() || !word(chars[j]);
        match run.parse::<f64>() {
            Ok(v)
                if free
                    && run.len() > LONG_NUMBER
                    && v.is_finite()
                    && run.matches('.').count() <= 1 =>
            {
                out.push_str(&format!("{v:e}"));
            }
            _ => out.push_str(&run),
        }
        i = end;
    }
    out
}

/// Longest number [`short_numbers`] leaves as it is [characters]: a `u64` has at most 20
/// digits, and an `f64` between 1e-7 and 1e21 prints shorter than this unless it carries all
/// 17 significant digits.
const LONG_NUMBER: usize = 24;

/// Crate-wide result alias.
pub type Result<T> = std::result::Result<T, Error>;

#[cfg(test)]
mod tests {
    use super::short_numbers;

    /// An f64 beyond 1e21 or far below 1 is printed in scientific notation, with the text
    /// around it, its sign and a full stop after it kept; seeds, ordinary values, paths and
    /// words with digits are left as they are.
    #[test]
    fn numbers_of_hundreds_of_digits_are_written_with_an_exponent() {
        let huge = format!("{}", 1e300);
        let line = format!("radius: {huge} must be at most 10, not -{huge}.");
        assert_eq!(
            short_numbers(&line),
            "radius: 1e300 must be at most 10, not -1e300."
        );
        let tiny = format!("{}", 1.5e-30);
        assert_eq!(short_numbers(&format!("d = {tiny} m")), "d = 1.5e-30 m");
        let float = format!("`{}.0`", 1e30);
        assert_eq!(short_numbers(&float), "`1e30`");
        for kept in [
            "seed 18446744073709551615 of 0..100",
            "0.05 must be above 0.04 [m]",
            "/tmp/1000000000000000000000000000/x.toml",
            "file_1000000000000000000000000000.toml",
            "v1000000000000000000000000000 is no number",
            "version 1.2.3.4.5.6.7.8.9.10.11.12.13",
        ] {
            assert_eq!(short_numbers(kept), kept);
        }
    }
}
