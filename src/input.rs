//! Reading the user's files: the one bounded reader behind every scenario, URDF, `summary.json`
//! and CSV that `twin` reads, so that an endless or huge file (`/dev/zero`, a log by mistake) is
//! refused by name after at most its limit in bytes, instead of being read until memory runs
//! out, and a file that is not UTF-8 text is refused with the offset of its first bad byte.
//!
//! The limits (docs/reference.md, "Input limits") leave a wide margin over what the twin writes
//! or ships: the scenarios under `scenarios/` are under 3 kB, `assets/mycobot280.urdf` 11 kB,
//! a run's `summary.json` about 6 kB. A 35 s `cluttered` run writes a 3.4 MB `distances.csv` (17
//! obstacles, 960 bytes a step) and a 1.5 MB `trajectory.csv`; with 64 random obstacles (the
//! most a scenario may draw) a step takes 3.8 kB and 420 bytes (measured over 32 s), 22.6 MB and
//! 2.5 MB for a 60 s run.

use std::io::Read;
use std::path::Path;

use crate::{Error, Result};

const MIB: u64 = 1024 * 1024;

/// Largest scenario file [bytes] (4 MiB; those under `scenarios/` are under 3 kB).
pub const SCENARIO_LIMIT: u64 = 4 * MIB;

/// Largest URDF file [bytes] (16 MiB; meshes are separate files, ours is 11 kB).
pub const URDF_LIMIT: u64 = 16 * MIB;

/// Largest `summary.json` that `twin report` reads [bytes] (16 MiB; a run writes about 6 kB).
pub const SUMMARY_LIMIT: u64 = 16 * MIB;

/// Largest `trajectory.csv` or `distances.csv` that `twin report` reads [bytes] (512 MiB: 23
/// times a 60 s run's `distances.csv` with 64 obstacles, 93 times one of `cluttered`).
pub const CSV_LIMIT: u64 = 512 * MIB;

/// The text of the file at `path`, at most `limit` bytes; `what` names the kind of file in the
/// message ("a scenario file"). Over the limit or not UTF-8: an [`Error::Io`] (exit status 2),
/// e.g. "cannot read /dev/zero: larger than 4 MiB (the limit for a scenario file)".
pub fn read_text(path: &Path, limit: u64, what: &str) -> Result<String> {
    let io = |source: std::io::Error| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    file.take(limit.saturating_add(1))
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > limit {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::FileTooLarge,
            format!("larger than {} (the limit for {what})", size_text(limit)),
        )));
    }
    String::from_utf8(bytes).map_err(|e| {
        let at = e.utf8_error().valid_up_to();
        let byte = e.as_bytes().get(at).copied().unwrap_or_default();
        io(std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text (byte 0x{byte:02x} at offset {at})"),
        ))
    })
}

/// A limit as people write it: "4 MiB", or bytes when it is not a whole number of MiB.
fn size_text(bytes: u64) -> String {
    if bytes >= MIB && bytes.is_multiple_of(MIB) {
        format!("{} MiB", bytes / MIB)
    } else {
        format!("{bytes} bytes")
    }
}
