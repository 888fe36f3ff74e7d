//! Prints every plan of a run (debugging aid): `cargo run --release --example plans -- test1 [ideal|physics] [SEED]`
use twin::sim::{run, PlantKind, RunConfig};
use twin::world::Scenario;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let name = args.get(1).map(String::as_str).unwrap_or("test1");
    let mut cfg = RunConfig::default();
    if args.get(2).map(String::as_str) == Some("ideal") {
        cfg.plant = PlantKind::Ideal;
    }
    let sc = Scenario::resolve(name).expect("scenario");
    // Extra settings as in `twin --set`: TWIN_SET="planner.retrace=true perception.memory_time=5".
    if let Ok(sets) = std::env::var("TWIN_SET") {
        for kv in sets.split_whitespace() {
            cfg.set_pair(kv).expect("a valid KEY=VALUE setting");
        }
    }
    let seed = args.get(3).and_then(|s| s.parse().ok());
    let r = run(&sc, seed, &cfg, &mut |_| true).expect("runs");
    for p in &r.plans {
        let s = &p.segment;
        println!(
            "{}t {:6.2} dur {:5.2} from ({:+.3},{:+.3},{:+.3}) temp ({:+.3},{:+.3},{:+.3}) inside {} vis {} maxcos {:.2} vol {:.2} l dmin {:.3} ik {:.1e} nofree {:?}",
            if p.reconfiguration { "R " } else { "  " }, s.t0, s.duration, s.start[0], s.start[1], s.start[2], p.temp_target.x, p.temp_target.y, p.temp_target.z,
            p.target_inside as u8, p.visible as u8, p.max_cos,
            p.polytope.as_ref().map_or(0.0, |q| q.volume() * 1e3), p.polytope.as_ref().map_or(0.0, |q| q.d_min), p.ik_residual, p.no_free_space
        );
    }
    print!("{}", r.summary.text());
}
