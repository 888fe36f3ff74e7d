//! The local free-space map the thesis proposes as future work (Ch. 5): the union of the
//! polytopes of a run. Each polytope was free when its scan was taken; the map remembers them
//! for drawing and for re-use (a point in any of them was seen free).

use nalgebra::Vector3;

use super::polytope::Polytope;

/// Union of free-space polytopes, in the order they were grown.
#[derive(Clone, Debug, Default)]
pub struct FreeSpaceMap {
    /// The polytopes, each free of returns when its scan was taken.
    pub polytopes: Vec<Polytope>,
    /// Scan time of each polytope [s].
    pub times: Vec<f64>,
}

impl FreeSpaceMap {
    /// Adds `poly`, grown from the scan taken at `time` [s].
    pub fn add(&mut self, poly: Polytope, time: f64) {
        self.polytopes.push(poly);
        self.times.push(time);
    }

    /// Whether `p` lies in some polytope of the map.
    pub fn contains(&self, p: &Vector3<f64>) -> bool {
        self.polytopes.iter().any(|q| q.contains(p, 0.0))
    }

    /// Number of polytopes in the map.
    pub fn len(&self) -> usize {
        self.polytopes.len()
    }

    /// Whether the map holds no polytope.
    pub fn is_empty(&self) -> bool {
        self.polytopes.is_empty()
    }
}
