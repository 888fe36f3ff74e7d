//! The oracle: is a scene solvable at all? A planner that sees the **true** geometry, to tell a
//! failure of the controller from a scene that no controller could do.
//!
//! It searches joint space with RRT-Connect in which every configuration keeps every arm body
//! at least `margin_m` (1 cm by default) from every obstacle, from the ground and from every
//! non-adjacent body of the arm ([`Truth::keeps`], the evaluator's exact signed distances), and
//! every joint within its position limits; an edge is checked every `resolution_rad` along the
//! straight joint motion. It asks for a route from q_init to any such posture with the end
//! effector at the target (position-only IK, [`position_ik`], from q_init and the first
//! [`FIRST_GOAL_SEEDS`] fixed seed postures, [`seed_postures`], or from all `goal_seeds` of
//! them when none of those keeps the margin; the roots of the second tree), within
//! `iterations`.
//! For `reach_and_return` the way home is that route reversed: it ends at q_init, whose end
//! effector is at p_init, and the scene it is checked against does not move (below), so a
//! scene whose target can be reached can be left again and the return needs no search of its
//! own.
//!
//! **Moving obstacles are left out**: the oracle plans against the obstacles whose motion is
//! `static` (the file's fixed ones and every random one), and reports how many movers it
//! ignored. At every instant the free space with the movers is a subset of the free space
//! without them, so a scene the oracle finds unsolvable stays unsolvable with them; a scene it
//! finds solvable may still need a mover waited out or outrun, which the controller must do.
//!
//! What the verdicts mean: *solvable* is a proof (the route, every waypoint and every edge
//! checked, is in [`Verdict::route`]); *unsolvable* means that no posture at a goal keeps the
//! margin among the IK solutions tried, or that the search found no route within its budget.
//! RRT-Connect is complete only in the limit, so an unsolvable verdict can be the budget's: the
//! larger `iterations`, the stronger it is. The margin makes both verdicts stricter than the
//! evaluator, which only counts contact: a run that passes closer than the margin can succeed
//! on a scene the oracle calls unsolvable.
//!
//! Deterministic: the samples come from a ChaCha8 RNG seeded by the run's seed (stream
//! [`ORACLE_STREAM`], apart from the random obstacles' and the LiDARs'), the seed postures are
//! fixed, so the same scenario, seed and settings give the same verdict and route.
//!
//! This reads the truth, so it belongs to the evaluator's side (`sim`); the robot's side never
//! calls it (`planner` and `control` do not import `sim`). `twin validate --oracle` and `twin
//! --scenario … --oracle` label their runs with it.

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::params::MotionLimits;
use crate::planner::reconfigure::{position_ik, seed_postures};
use crate::robot::{Chain, Fk, JointVector, Workspace, N_JOINTS};
use crate::world::{Motion, Scenario, SceneGeometry, Task, Truth, TruthParams};
use crate::{Error, Result};

/// The ChaCha8 stream of the oracle's samples (the random obstacles draw from stream 0, the
/// LiDARs from 1, 2, …).
pub const ORACLE_STREAM: u64 = 0x04ac_1e00;

/// Seed postures of the goal IK tried first; all `goal_seeds` only when none of these (nor the
/// start) gives a posture that keeps the margin.
pub const FIRST_GOAL_SEEDS: usize = 64;

/// The oracle's settings (`twin … --oracle-margin`, `--oracle-iterations`; the rest are fixed
/// by the command line at their defaults).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OracleParams {
    /// What every body keeps from obstacles, the ground and every non-adjacent body [m].
    pub margin_m: f64,
    /// RRT-Connect iterations of the search (each one sample, one extension, one connection).
    pub iterations: usize,
    /// Longest joint motion of one tree extension, in the largest joint [rad].
    pub step_rad: f64,
    /// Edges are checked every this much motion of the largest joint [rad].
    pub resolution_rad: f64,
    /// Most fixed seed postures of the goal IK: the start and the first [`FIRST_GOAL_SEEDS`]
    /// are tried, the rest only when those give no posture that keeps the margin.
    pub goal_seeds: usize,
}

impl Default for OracleParams {
    fn default() -> Self {
        OracleParams {
            margin_m: 0.01,
            iterations: 20_000,
            step_rad: 0.15,
            resolution_rad: 0.02,
            goal_seeds: 1000,
        }
    }
}

impl OracleParams {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> Result<()> {
        let bad = |what: &str, msg: String| Err(Error::invalid(format!("oracle.{what}"), msg));
        if !(self.margin_m.is_finite() && (0.0..=0.1).contains(&self.margin_m)) {
            return bad(
                "margin_m",
                format!("{} must be in [0, 0.1] m", self.margin_m),
            );
        }
        if !(1..=1_000_000).contains(&self.iterations) {
            return bad(
                "iterations",
                format!("{} must be in 1..=1000000", self.iterations),
            );
        }
        if !(self.step_rad.is_finite() && self.step_rad > 0.0 && self.step_rad <= 1.0) {
            return bad(
                "step_rad",
                format!("{} must be in (0, 1] rad", self.step_rad),
            );
        }
        if !(self.resolution_rad.is_finite()
            && self.resolution_rad > 0.0
            && self.resolution_rad <= self.step_rad)
        {
            return bad(
                "resolution_rad",
                format!(
                    "{} must be in (0, step_rad = {}] rad",
                    self.resolution_rad, self.step_rad
                ),
            );
        }
        if self.goal_seeds > 10_000 {
            return bad(
                "goal_seeds",
                format!("{} must be at most 10000", self.goal_seeds),
            );
        }
        Ok(())
    }
}

/// Why the oracle calls a scene unsolvable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Unsolvable {
    /// q_init itself does not keep the margin.
    Start,
    /// No IK solution with the end effector at the target keeps the margin.
    NoPosture,
    /// Postures at the target keep it, but the search found no route to one within its budget.
    NoRoute,
}

/// The oracle's answer for one scene.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    /// A route was found for the whole task.
    pub solvable: bool,
    /// Why not, when not.
    pub reason: Option<Unsolvable>,
    /// Postures at the target that keep the margin (distinct IK solutions need not be distinct
    /// postures; 0 when the start was blocked).
    pub target_postures: usize,
    /// RRT-Connect iterations used.
    pub iterations: usize,
    /// Moving obstacles left out of the search.
    pub ignored_movers: usize,
    /// The route, when solvable: q_init, the waypoints, a posture at the target, then (for
    /// `reach_and_return`) the same waypoints back to q_init; every waypoint and every straight
    /// joint motion between two keeps the margin [rad].
    pub route: Vec<JointVector>,
}

impl Verdict {
    /// One line: solvable or why not, with the counts.
    pub fn detail(&self, params: &OracleParams) -> String {
        let mm = params.margin_m * 1e3;
        let what = match self.reason {
            None => format!("solvable with {mm:.0} mm margin"),
            Some(Unsolvable::Start) => format!("unsolvable: q_init is within {mm:.0} mm"),
            Some(Unsolvable::NoPosture) => {
                format!("unsolvable: no posture at the target keeps {mm:.0} mm")
            }
            Some(Unsolvable::NoRoute) => format!(
                "unsolvable: no route to the target found in {} iterations with {mm:.0} mm margin",
                params.iterations
            ),
        };
        let mut s = format!(
            "{what} ({} at the target, {}",
            count(self.target_postures, "posture"),
            count(self.iterations, "iteration")
        );
        if self.solvable {
            s += &format!(", a route of {}", count(self.route.len(), "waypoint"));
        }
        if self.ignored_movers > 0 {
            s += &format!(
                ", {} left out",
                count(self.ignored_movers, "moving obstacle")
            );
        }
        s + ")"
    }
}

/// `n` and `what`, plural unless `n` is 1.
fn count(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}

/// The oracle: an RRT-Connect over the true static scene (see the module docs). Shareable
/// between threads: each call builds its own evaluator.
pub struct Oracle {
    params: OracleParams,
    chain: Chain,
    workspace: Workspace,
    seeds: Vec<JointVector>,
}

impl Oracle {
    /// The oracle with `params` (checked) for the MyCobot280.
    pub fn new(params: OracleParams) -> Result<Oracle> {
        params.validate()?;
        let chain = Chain::mycobot280();
        let seeds = seed_postures(&chain, params.goal_seeds);
        Ok(Oracle {
            params,
            chain,
            workspace: Workspace::mycobot280(),
            seeds,
        })
    }

    /// Its settings.
    pub fn params(&self) -> &OracleParams {
        &self.params
    }

    /// Whether the scene of `scenario` with `seed` (the scenario's own when None, as a run
    /// takes it) is solvable. Errors: the scene cannot be instantiated.
    pub fn solvable(&self, scenario: &Scenario, seed: Option<u64>) -> Result<Verdict> {
        let world = scenario.instantiate_with(seed, &self.chain, &self.workspace)?;
        let (fixed, movers): (Vec<_>, Vec<_>) = world
            .obstacles
            .into_iter()
            .partition(|o| matches!(o.motion, Motion::Static));
        let scene = SceneGeometry::new(&fixed, scenario.ground_z);
        let mut rng = ChaCha8Rng::seed_from_u64(world.seed);
        rng.set_stream(ORACLE_STREAM);
        let mut check = Check {
            chain: &self.chain,
            truth: Truth::new(
                &self.chain,
                &MotionLimits::default(),
                &TruthParams::default(),
            )?,
            scene: &scene,
            fk: Fk::default(),
            margin: self.params.margin_m,
            limits: self.chain.position_limits(),
            resolution: self.params.resolution_rad,
        };
        let mut v = Verdict {
            solvable: false,
            reason: None,
            target_postures: 0,
            iterations: 0,
            ignored_movers: movers.len(),
            route: Vec::new(),
        };
        v.reason = self.search(scenario, &mut check, &mut rng, &mut v).err();
        v.solvable = v.reason.is_none();
        if !v.solvable {
            v.route.clear();
        }
        Ok(v)
    }

    /// The route of the task into `v`; the reason when there is none.
    fn search(
        &self,
        sc: &Scenario,
        check: &mut Check,
        rng: &mut ChaCha8Rng,
        v: &mut Verdict,
    ) -> std::result::Result<(), Unsolvable> {
        if !check.free(&sc.q_init) {
            return Err(Unsolvable::Start);
        }
        let first = FIRST_GOAL_SEEDS.min(self.seeds.len());
        let mut postures = self.postures(&sc.target, &sc.q_init, &self.seeds[..first], check);
        if postures.is_empty() {
            postures = self.postures(&sc.target, &sc.q_init, &self.seeds[first..], check);
        }
        v.target_postures = postures.len();
        if postures.is_empty() {
            return Err(Unsolvable::NoPosture);
        }
        let (route, used) = self.connect(&sc.q_init, &postures, check, rng);
        v.iterations = used;
        v.route = route.ok_or(Unsolvable::NoRoute)?;
        if sc.task == Task::ReachAndReturn {
            // The way out reversed ends at q_init, whose end effector is at p_init.
            let back: Vec<JointVector> = v.route.iter().rev().skip(1).copied().collect();
            v.route.extend(back);
        }
        Ok(())
    }

    /// The IK solutions at `p` from `seeds` and `start` that keep the margin.
    fn postures(
        &self,
        p: &Vector3<f64>,
        start: &JointVector,
        seeds: &[JointVector],
        check: &mut Check,
    ) -> Vec<JointVector> {
        seeds
            .iter()
            .chain(std::iter::once(start))
            .filter_map(|s| position_ik(&self.chain, p, s))
            .filter(|q| check.free(q))
            .collect()
    }

    /// RRT-Connect from `start` to any of `goals` (all roots of the second tree): the route
    /// (start first, a goal last) or None, and the iterations used.
    fn connect(
        &self,
        start: &JointVector,
        goals: &[JointVector],
        check: &mut Check,
        rng: &mut ChaCha8Rng,
    ) -> (Option<Vec<JointVector>>, usize) {
        let (lo, hi) = check.limits;
        let mut trees = [Tree::rooted(&[*start]), Tree::rooted(goals)];
        let mut a = 0;
        for it in 1..=self.params.iterations {
            let r = JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
            let (x, y) = trees.split_at_mut(1);
            let (ta, tb) = if a == 0 {
                (&mut x[0], &mut y[0])
            } else {
                (&mut y[0], &mut x[0])
            };
            let ia = ta.nearest(&r);
            let qa = steer(&ta.q[ia], &r, self.params.step_rad);
            if check.edge(&ta.q[ia], &qa) {
                let na = ta.push(qa, ia);
                if let Some(nb) = self.extend_to(tb, &qa, check) {
                    let (ns, ng) = if a == 0 { (na, nb) } else { (nb, na) };
                    let mut route = trees[0].to_root(ns);
                    route.reverse();
                    // The meeting configuration is in both trees.
                    route.extend(trees[1].to_root(ng).into_iter().skip(1));
                    return (Some(route), it);
                }
            }
            a = 1 - a;
        }
        (None, self.params.iterations)
    }

    /// Grows `t` from its node nearest `q` towards `q` in steps while the edges are free; the
    /// node at `q` when it gets there.
    fn extend_to(&self, t: &mut Tree, q: &JointVector, check: &mut Check) -> Option<usize> {
        let mut i = t.nearest(q);
        loop {
            let next = steer(&t.q[i], q, self.params.step_rad);
            if !check.edge(&t.q[i], &next) {
                return None;
            }
            i = t.push(next, i);
            if (next - q).amax() < 1e-9 {
                return Some(i);
            }
        }
    }
}

/// The oracle's validity check: joint limits and the margin against the true static scene.
struct Check<'a> {
    chain: &'a Chain,
    truth: Truth,
    scene: &'a SceneGeometry,
    fk: Fk,
    margin: f64,
    limits: ([f64; N_JOINTS], [f64; N_JOINTS]),
    resolution: f64,
}

impl Check<'_> {
    /// `q` is within the limits and keeps the margin.
    fn free(&mut self, q: &JointVector) -> bool {
        let (lo, hi) = self.limits;
        if (0..N_JOINTS).any(|i| q[i] < lo[i] || q[i] > hi[i]) {
            return false;
        }
        self.chain.fk_into(q, &mut self.fk);
        self.truth.keeps(&self.fk.bodies, self.scene, self.margin)
    }

    /// Every `resolution` along the straight joint motion a → b (a itself not checked) is free.
    fn edge(&mut self, a: &JointVector, b: &JointVector) -> bool {
        let n = (((b - a).amax() / self.resolution).ceil() as usize).max(1);
        (1..=n).all(|i| self.free(&(a + (b - a) * (i as f64 / n as f64))))
    }
}

/// At most `step` of the largest joint from `a` towards `b`.
fn steer(a: &JointVector, b: &JointVector, step: f64) -> JointVector {
    let d = b - a;
    let n = d.amax();
    if n <= step {
        *b
    } else {
        a + d * (step / n)
    }
}

/// A search tree: configurations and their parents (a root is its own parent).
struct Tree {
    q: Vec<JointVector>,
    parent: Vec<usize>,
}

impl Tree {
    /// A tree of the roots `roots`.
    fn rooted(roots: &[JointVector]) -> Tree {
        Tree {
            q: roots.to_vec(),
            parent: (0..roots.len()).collect(),
        }
    }

    /// The node nearest `p` (Euclidean; the first of equals).
    fn nearest(&self, p: &JointVector) -> usize {
        let mut best = (0, f64::INFINITY);
        for (i, q) in self.q.iter().enumerate() {
            let d = (q - p).norm_squared();
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    /// Adds `q` under `parent`; its index.
    fn push(&mut self, q: JointVector, parent: usize) -> usize {
        self.q.push(q);
        self.parent.push(parent);
        self.q.len() - 1
    }

    /// The configurations from node `i` up to its root.
    fn to_root(&self, mut i: usize) -> Vec<JointVector> {
        let mut out = vec![self.q[i]];
        while self.parent[i] != i {
            i = self.parent[i];
            out.push(self.q[i]);
        }
        out
    }
}
