//! Range denoising for a noisy LiDAR (`lidar.noise` > 0; beyond the thesis, whose sensor is
//! exact): each return is moved along its ray onto the plane fitted to its 3 × 3 block of
//! neighbouring returns, where that block is a plane within the noise.
//!
//! Why: the obstacle points of a link are the nearest returns of each cluster, the polytope
//! stops at the nearest return, and the memory keeps what it saw. With Gaussian range noise
//! of σ the nearest of many returns of a surface lies about 3σ in front of it, so every
//! surface looks 3σ = 1.5 cm nearer at σ = 5 mm (`table` under its top: 3 of 50 runs
//! succeeded). A least-squares plane through n returns has about σ/√n of noise along its
//! normal.
//!
//! Where the block is not one plane within the noise (an edge, a corner, a surface curved
//! more than the noise over one ray gap, rays lost or missing) the return is left as read, and
//! no return moves by more than 3 standard deviations of its reading's error: at worst a
//! return stays as noisy as the sensor made it. Written by hand: a 3 × 3 eigenproblem per
//! return on a fixed ray grid, which no point-cloud crate offers without copying the scan.

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

use super::memory::RayGrid;
use super::Scan;
use crate::params::LidarParams;

/// The fewest returns (the centre included) a block needs for a plane.
const MIN_BLOCK: usize = 6;

/// The denoiser of one LiDAR's scans.
#[derive(Clone, Debug)]
pub struct RangeDenoiser {
    grid: RayGrid,
    /// σ of a reading's error along its ray: the range noise and the rounding up to d_res.
    sigma: f64,
    /// Largest angle between neighbouring rays [rad].
    gap: f64,
    /// Denoised distances of the scan being processed (read from the raw ones).
    out: Vec<f64>,
}

impl RangeDenoiser {
    /// A denoiser for scans of `lidar`; `None` for a noiseless LiDAR (nothing to remove).
    pub fn new(lidar: &LidarParams) -> Option<RangeDenoiser> {
        (lidar.noise > 0.0).then(|| RangeDenoiser {
            grid: RayGrid::new(lidar),
            sigma: (lidar.noise.powi(2) + lidar.d_res.powi(2) / 12.0).sqrt(),
            gap: lidar
                .azimuth_step_deg
                .max(lidar.elevation_step_deg)
                .to_radians(),
            out: Vec::new(),
        })
    }

    /// Moves every return of `scan` whose block is a plane within the noise onto that plane,
    /// along its ray (distance and point); every other ray is left as it is.
    pub fn apply(&mut self, scan: &mut Scan) {
        let n = self.grid.len();
        if scan.distances.len() != n || scan.points.len() != n || scan.directions.len() != n {
            return;
        }
        self.out.clear();
        self.out.extend_from_slice(&scan.distances);
        let mut block: [Vector3<f64>; 9] = [Vector3::zeros(); 9];
        for k in 0..n {
            if !scan.is_return(k) {
                continue;
            }
            let r = scan.distances[k];
            // Neighbours of the same surface: within the noise of each other plus what a plane
            // at 45° incidence changes over one ray gap.
            let gate = 3.0 * std::f64::consts::SQRT_2 * self.sigma + r * self.gap;
            let m = self.block(scan, k, r, gate, &mut block);
            if m < MIN_BLOCK {
                continue;
            }
            if let Some(t) = self.onto_plane(scan, k, &block[..m]) {
                self.out[k] = t;
            }
        }
        for k in 0..n {
            let t = self.out[k];
            if t != scan.distances[k] {
                scan.distances[k] = t;
                scan.points[k] = scan.origin + scan.directions[k] * t;
            }
        }
    }

    /// The returns of the 3 × 3 block around ray `k` within `gate` of its reading `r` (the
    /// centre first) into `block`; how many.
    fn block(
        &self,
        scan: &Scan,
        k: usize,
        r: f64,
        gate: f64,
        block: &mut [Vector3<f64>; 9],
    ) -> usize {
        block[0] = scan.points[k];
        let mut m = 1;
        for j in self.grid.block(k).filter(|&j| j != k) {
            if scan.is_return(j) && (scan.distances[j] - r).abs() <= gate {
                block[m] = scan.points[j];
                m += 1;
            }
        }
        m
    }

    /// The distance along ray `k` to the least-squares plane of `pts`, when the plane fits
    /// within the noise (RMS distance of the points at most 1.5 σ) and the move is at most 3 σ.
    fn onto_plane(&self, scan: &Scan, k: usize, pts: &[Vector3<f64>]) -> Option<f64> {
        let inv = 1.0 / pts.len() as f64;
        let c = pts.iter().sum::<Vector3<f64>>() * inv;
        let mut cov = Matrix3::zeros();
        for p in pts {
            let d = p - c;
            cov += d * d.transpose();
        }
        cov *= inv;
        let eig = SymmetricEigen::new(cov);
        let (i_min, &l_min) = eig
            .eigenvalues
            .iter()
            .enumerate()
            .min_by(|a, b| a.1.total_cmp(b.1))?;
        // The spread along the normal is the noise projected on it (at most σ for a plane).
        let spread = l_min.max(0.0).sqrt();
        if spread.is_nan() || spread > 1.5 * self.sigma {
            return None;
        }
        let normal = eig.eigenvectors.column(i_min).into_owned();
        let u = scan.directions[k];
        let un = normal.dot(&u);
        // A plane seen at grazing incidence moves the reading far for a small tilt.
        if un.abs() < 0.3 {
            return None;
        }
        let t = normal.dot(&(c - scan.origin)) / un;
        let r = scan.distances[k];
        (t.is_finite() && (t - r).abs() <= 3.0 * self.sigma && t > 0.0 && t < scan.range)
            .then_some(t)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::{Lidar, SceneGeometry};

    const GROUND: f64 = -0.05;

    /// Heights above the floor of the floor returns of `scan` (positive: in front of it).
    fn heights(scan: &Scan) -> Vec<f64> {
        (0..scan.points.len())
            .filter(|&k| scan.is_return(k))
            .map(|k| scan.points[k].z - GROUND)
            .collect()
    }

    /// The floor 0.25 m below the sensor, σ = 5 mm, 20 scans: the nearest 1 % of the denoised
    /// returns lie less than 0.4 times as far in front of it as the noisy ones, the readings
    /// scatter about it less, and no return moves by more than 3 σ of the reading's error.
    #[test]
    fn a_noisy_floor_is_brought_back_to_its_plane() {
        let p = LidarParams {
            noise: 0.005,
            ..LidarParams::default()
        };
        let mut lidar = Lidar::new(&p).unwrap();
        lidar.seed(11, 0);
        let scene = SceneGeometry::new(&[], GROUND);
        let origin = Vector3::new(0.0, 0.0, 0.2);
        let mut den = RangeDenoiser::new(&p).expect("a noisy LiDAR");
        let (mut all_raw, mut all_den) = (Vec::new(), Vec::new());
        let (mut var_raw, mut var_den, mut n) = (0.0, 0.0, 0.0);
        for i in 0..20 {
            let raw = lidar.scan(&scene, &origin, i as f64 * 0.01);
            let mut scan = raw.clone();
            den.apply(&mut scan);
            for k in 0..raw.distances.len() {
                assert!((scan.distances[k] - raw.distances[k]).abs() <= 3.0 * den.sigma + 1e-12);
            }
            let (h_raw, h_den) = (heights(&raw), heights(&scan));
            all_raw.extend_from_slice(&h_raw);
            all_den.extend_from_slice(&h_den);
            // The readings round up by d_res / 2 on average: scatter about that.
            for (a, b) in h_raw.iter().zip(&h_den) {
                var_raw += (a + p.d_res / 2.0).powi(2);
                var_den += (b + p.d_res / 2.0).powi(2);
                n += 1.0;
            }
        }
        // How far in front of the floor the nearest 1 % of the returns lie.
        let p99 = |v: &mut Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() * 99 / 100]
        };
        let (q_raw, q_den) = (p99(&mut all_raw), p99(&mut all_den));
        // Measured: 5.7 mm and 1.2 mm. Rays next to the blind cone below the sensor have too few
        // neighbours for a plane and stay as read (the largest, 14.4 mm, is one of them).
        assert!(
            q_raw > p.noise && q_den < 0.4 * q_raw,
            "raw {q_raw}, denoised {q_den}"
        );
        // The scatter about the floor halves (RMS 4.8 → 2.4 mm).
        let (rms_raw, rms_den) = ((var_raw / n).sqrt(), (var_den / n).sqrt());
        assert!(rms_den < 0.6 * rms_raw, "{rms_den} vs {rms_raw}");
    }

    /// A noiseless LiDAR gets no denoiser: its scans are used as read.
    #[test]
    fn a_noiseless_lidar_gets_no_denoiser() {
        assert!(RangeDenoiser::new(&LidarParams::default()).is_none());
    }
}
