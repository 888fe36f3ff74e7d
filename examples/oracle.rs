//! Diagnosis: is a scene solvable at all? A thin wrapper over [`twin::sim::oracle`] (the
//! RRT-Connect over the true static scene that `twin validate --oracle` uses) that runs the
//! oracle alone, without the controller, over a range of seeds.
//! `cargo run --release --example oracle -- SCENARIO [FIRST [END [ITERATIONS [MARGIN_M [GOAL_SEEDS]]]]]`,
//! e.g. `cargo run --release --example oracle -- cluttered 0 100`.
use twin::sim::oracle::{Oracle, OracleParams};
use twin::world::Scenario;

fn main() -> twin::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let arg = |i: usize| a.get(i).and_then(|s| s.parse::<f64>().ok());
    let scenario = Scenario::resolve(a.get(1).map_or("cluttered", |s| s))?;
    let s0 = arg(2).map_or(0, |x| x as u64);
    let s1 = arg(3).map_or(s0 + 1, |x| x as u64);
    let mut params = OracleParams::default();
    if let Some(n) = arg(4) {
        params.iterations = n as usize;
    }
    if let Some(m) = arg(5) {
        params.margin_m = m;
    }
    if let Some(n) = arg(6) {
        params.goal_seeds = n as usize;
    }
    let oracle = Oracle::new(params)?;
    let t0 = std::time::Instant::now();
    let mut solvable = 0;
    for seed in s0..s1 {
        let v = oracle.solvable(&scenario, Some(seed))?;
        solvable += v.solvable as usize;
        println!("seed {seed}: {}", v.detail(oracle.params()));
    }
    println!(
        "{solvable} of {} solvable by the oracle ({:.1} s)",
        s1 - s0,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}
