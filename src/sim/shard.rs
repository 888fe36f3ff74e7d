//! `--shard auto`: which shard of a `twin validate` this process runs, read from the cluster
//! engine's environment: a Slurm job array's task or a Kubernetes Indexed Job's completion
//! index (docs/cluster.md).
//!
//! * **Slurm** (`sbatch --array=…`): `SLURM_ARRAY_TASK_ID`, `SLURM_ARRAY_TASK_COUNT`, and
//!   `SLURM_ARRAY_TASK_MIN` / `SLURM_ARRAY_TASK_STEP` when set (an array may start at 0 or 1,
//!   or at any index, and may step: `--array=1-10`, `--array=0-9`, `--array=0-18:2` are each ten
//!   shards). The shard is 1 + (ID − MIN) / STEP of COUNT; MIN absent is 0, STEP absent is 1.
//!   A task index that does not fall on that grid is refused: give the array as one range
//!   (`A-B` or `A-B:S`), not as a list.
//! * **Kubernetes** (`completionMode: Indexed`): `JOB_COMPLETION_INDEX` (0-based); the count,
//!   which the pod's environment does not hold, from `--shard-count N` or, failing that, from
//!   `TWIN_SHARD_COUNT`.
//!
//! Slurm's variables are read first. `--shard-count`, when given, must agree with Slurm's count.

use super::validate::parse_shard;
use crate::{Error, Result};

/// The environment variable that gives the shard count to a Kubernetes Indexed Job's pods when
/// `--shard-count` is not given.
pub const SHARD_COUNT_ENV: &str = "TWIN_SHARD_COUNT";

fn bad(message: impl Into<String>) -> Error {
    Error::invalid("--shard auto", message)
}

/// An environment variable as a non-negative integer (None when unset or empty).
fn number(env: &dyn Fn(&str) -> Option<String>, name: &str) -> Result<Option<u64>> {
    match env(name) {
        None => Ok(None),
        Some(v) if v.trim().is_empty() => Ok(None),
        Some(v) => v.trim().parse::<u64>().map(Some).map_err(|_| {
            bad(format!(
                "{name}='{}' is not a non-negative integer",
                crate::error::plain(&v)
            ))
        }),
    }
}

/// The shard (I, N), 1-based I, of `--shard SPEC` (`I/N` or `auto`) with `--shard-count`,
/// reading the environment through `env` (`std::env::var` in the binary; a map in tests).
pub fn resolve_shard(
    spec: &str,
    shard_count: Option<u64>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<(u64, u64)> {
    if spec.trim() != "auto" {
        if shard_count.is_some() {
            return Err(Error::invalid(
                "--shard-count",
                "is only for --shard auto (--shard I/N gives the count itself)",
            ));
        }
        return parse_shard(spec);
    }
    if shard_count == Some(0) {
        return Err(Error::invalid("--shard-count", "0 must be at least 1"));
    }
    if let Some(id) = number(env, "SLURM_ARRAY_TASK_ID")? {
        return slurm(id, shard_count, env);
    }
    if let Some(index) = number(env, "JOB_COMPLETION_INDEX")? {
        let count = match shard_count {
            Some(n) => n,
            None => number(env, SHARD_COUNT_ENV)?.ok_or_else(|| {
                bad(format!(
                    "JOB_COMPLETION_INDEX={index} (a Kubernetes Indexed Job) but no count: give --shard-count N (the Job's completions) or set {SHARD_COUNT_ENV}"
                ))
            })?,
        };
        if count == 0 {
            return Err(bad(format!("{SHARD_COUNT_ENV}=0 must be at least 1")));
        }
        if index >= count {
            return Err(bad(format!(
                "JOB_COMPLETION_INDEX={index} is not below the count {count} (the index is 0-based)"
            )));
        }
        return Ok((index + 1, count));
    }
    Err(bad(
        "neither a Slurm array task (SLURM_ARRAY_TASK_ID) nor a Kubernetes Indexed Job (JOB_COMPLETION_INDEX) is in the environment; give --shard I/N",
    ))
}

/// The shard of Slurm array task `id`.
fn slurm(
    id: u64,
    shard_count: Option<u64>,
    env: &dyn Fn(&str) -> Option<String>,
) -> Result<(u64, u64)> {
    let count = number(env, "SLURM_ARRAY_TASK_COUNT")?.ok_or_else(|| {
        bad(format!(
            "SLURM_ARRAY_TASK_ID={id} is set but SLURM_ARRAY_TASK_COUNT is not"
        ))
    })?;
    if count == 0 {
        return Err(bad("SLURM_ARRAY_TASK_COUNT=0 must be at least 1"));
    }
    if let Some(n) = shard_count {
        if n != count {
            return Err(Error::invalid(
                "--shard-count",
                format!("{n} differs from SLURM_ARRAY_TASK_COUNT={count}"),
            ));
        }
    }
    let min = number(env, "SLURM_ARRAY_TASK_MIN")?.unwrap_or(0);
    let step = number(env, "SLURM_ARRAY_TASK_STEP")?.unwrap_or(1).max(1);
    if id < min || !(id - min).is_multiple_of(step) {
        return Err(bad(format!(
            "SLURM_ARRAY_TASK_ID={id} is not on the array's grid MIN={min}, STEP={step}: give the array as one range (--array=A-B or A-B:S)"
        )));
    }
    let index = (id - min) / step;
    if index >= count {
        return Err(bad(format!(
            "SLURM_ARRAY_TASK_ID={id} is task {} of an array of SLURM_ARRAY_TASK_COUNT={count} from SLURM_ARRAY_TASK_MIN={min} with step {step}: give the array as one range (--array=A-B or A-B:S){}",
            index + 1,
            if env("SLURM_ARRAY_TASK_MIN").is_none() {
                " (SLURM_ARRAY_TASK_MIN is not set, taken as 0)"
            } else {
                ""
            }
        )));
    }
    Ok((index + 1, count))
}
