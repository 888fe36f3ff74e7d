//! Diagnosis: is a scene solvable at all? An RRT-Connect in joint space that sees the TRUE
//! obstacles (an oracle, never the controller) from q_init to any collision-free configuration
//! with the end effector at the target, then from there to one at p_init.
//! `cargo run --release --example oracle -- cluttered 0 100 [iterations]`
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use twin::params::MotionLimits;
use twin::planner::reconfigure::{position_ik, seed_postures};
use twin::robot::{Chain, JointVector, Workspace};
use twin::world::{Scenario, Truth, TruthParams};

const MARGIN: f64 = 0.005;
const STEP: f64 = 0.15;
const RES: f64 = 0.02;

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let sc = Scenario::resolve(a.get(1).map_or("cluttered", |s| s)).expect("scenario");
    let s0: u64 = a.get(2).and_then(|s| s.parse().ok()).unwrap_or(0);
    let s1: u64 = a.get(3).and_then(|s| s.parse().ok()).unwrap_or(s0 + 1);
    let iters: usize = a.get(4).and_then(|s| s.parse().ok()).unwrap_or(4000);
    let chain = Chain::mycobot280();
    let ws = Workspace::mycobot280();
    let (lo, hi) = chain.position_limits();
    let seeds = seed_postures(&chain, 64);
    let mut solvable = 0;
    for seed in s0..s1 {
        let world = sc.instantiate_with(Some(seed), &chain, &ws).expect("world");
        let mut truth =
            Truth::new(&chain, &MotionLimits::default(), &TruthParams::default()).unwrap();
        let mut free = |q: &JointVector| {
            if (0..6).any(|i| q[i] < lo[i] || q[i] > hi[i]) {
                return false;
            }
            let d = truth.distances(&chain.fk(q).bodies, &world.geometry);
            d.clearance >= MARGIN && d.self_clearance >= MARGIN
        };
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let q0 = sc.q_init;
        let goals = |p: &nalgebra::Vector3<f64>,
                     free: &mut dyn FnMut(&JointVector) -> bool|
         -> Vec<JointVector> {
            seeds
                .iter()
                .chain(std::iter::once(&q0))
                .filter_map(|s| position_ik(&chain, p, s))
                .filter(|q| free(q))
                .collect()
        };
        let g_target = goals(&sc.target, &mut free);
        let out = connect(&q0, &g_target, &mut free, &mut rng, iters, &lo, &hi);
        let back = out.and_then(|qt| {
            let g_home = goals(&sc.p_init, &mut free);
            connect(&qt, &g_home, &mut free, &mut rng, iters, &lo, &hi).map(|_| ())
        });
        let ok = back.is_some();
        solvable += ok as usize;
        println!(
            "seed {seed}: {} goal postures at the target; out {} back {}",
            g_target.len(),
            if out.is_some() { "found" } else { "NOT found" },
            if ok { "found" } else { "-" }
        );
    }
    println!("{solvable} of {} solvable by the oracle", s1 - s0);
}

fn steer(a: &JointVector, b: &JointVector, step: f64) -> JointVector {
    let d = b - a;
    let n = d.amax();
    if n <= step {
        *b
    } else {
        a + d * (step / n)
    }
}

fn edge_free(a: &JointVector, b: &JointVector, free: &mut dyn FnMut(&JointVector) -> bool) -> bool {
    let n = (((b - a).amax() / RES).ceil() as usize).max(1);
    (1..=n).all(|i| free(&(a + (b - a) * (i as f64 / n as f64))))
}

/// RRT-Connect from `start` to any of `goals`; returns the goal reached.
fn connect(
    start: &JointVector,
    goals: &[JointVector],
    free: &mut dyn FnMut(&JointVector) -> bool,
    rng: &mut ChaCha8Rng,
    iters: usize,
    lo: &[f64; 6],
    hi: &[f64; 6],
) -> Option<JointVector> {
    if goals.is_empty() {
        return None;
    }
    // Trees: (config, parent); tree b holds every goal as a root (root index = goal index).
    let mut ta: Vec<(JointVector, usize)> = vec![(*start, 0)];
    let mut tb: Vec<(JointVector, usize)> =
        goals.iter().enumerate().map(|(i, g)| (*g, i)).collect();
    let root_of = |t: &Vec<(JointVector, usize)>, mut i: usize, n_roots: usize| {
        while i >= n_roots {
            i = t[i].1;
        }
        i
    };
    let n_goals = goals.len();
    let mut swapped = false;
    for _ in 0..iters {
        let r = JointVector::from_fn(|i, _| rng.random_range(lo[i]..hi[i]));
        let near = |t: &Vec<(JointVector, usize)>, p: &JointVector| {
            (0..t.len())
                .min_by(|&i, &j| (t[i].0 - p).norm().total_cmp(&(t[j].0 - p).norm()))
                .unwrap()
        };
        let ia = near(&ta, &r);
        let qa = steer(&ta[ia].0, &r, STEP);
        if !edge_free(&ta[ia].0, &qa, free) {
            std::mem::swap(&mut ta, &mut tb);
            swapped = !swapped;
            continue;
        }
        ta.push((qa, ia));
        // Connect the other tree towards qa greedily.
        let mut ib = near(&tb, &qa);
        loop {
            let qb = steer(&tb[ib].0, &qa, STEP);
            if !edge_free(&tb[ib].0, &qb, free) {
                break;
            }
            tb.push((qb, ib));
            ib = tb.len() - 1;
            if (qb - qa).amax() < 1e-9 {
                let goal_tree = if swapped { &ta } else { &tb };
                let idx = if swapped { ta.len() - 1 } else { ib };
                let _ = goal_tree;
                let root = root_of(if swapped { &ta } else { &tb }, idx, n_goals);
                return Some(goals[root]);
            }
        }
        std::mem::swap(&mut ta, &mut tb);
        swapped = !swapped;
    }
    None
}
