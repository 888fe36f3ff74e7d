//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod scene;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use twin::params::{LidarParams, LinkRef};
use twin::robot::{Chain, JointVector};

/// A self-occluding LiDAR on the base, 0.2 m out along x at the height of link 1's column (a
/// cylinder of radius 0.024 m on the z axis, z 0.02–0.12 m): its ray back along −x stops at the
/// column's surface, 0.176 m away.
pub fn column_lidar() -> LidarParams {
    LidarParams {
        link: LinkRef::Index(0),
        xyz: [0.2, 0.0, 0.07],
        self_occlusion: true,
        ..LidarParams::default()
    }
}

/// A seeded RNG, so every test is repeatable.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// A uniformly random configuration within the chain's position limits.
pub fn random_q(chain: &Chain, rng: &mut ChaCha8Rng) -> JointVector {
    JointVector::from_fn(|k, _| {
        let l = &chain.joints[k].limits;
        rng.random_range(l.lower..=l.upper)
    })
}

/// Path of a test fixture file.
pub fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Runs the `twin` binary: exit code, stdout, stderr.
pub fn twin(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_twin"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
