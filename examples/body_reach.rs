//! How far each body's collision primitives reach beyond the link segment the MPC's obstacle
//! dampers use for it (frame origin k−1 → k for body k): the body margin must cover this.
//! `cargo run --release --example body_reach`
use parry3d_f64::math::Vector;
use twin::perception::closest::closest_on_segment;
use twin::robot::{Chain, JointVector};
use twin::world::geometry::{vec_from_glam, ArmGeometry};

fn main() {
    let chain = Chain::mycobot280();
    let arm = ArmGeometry::new(&chain).expect("primitives");
    let mut rng = 1u64;
    let mut next = || {
        rng = rng
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((rng >> 11) as f64) / ((1u64 << 53) as f64)
    };
    let mut worst = [0.0f64; 7];
    let mut poses = Vec::new();
    for _ in 0..200 {
        let q = JointVector::from_fn(|_, _| (next() - 0.5) * 5.0);
        let fk = chain.fk(&q);
        arm.world_poses(&fk.bodies, &mut poses);
        for (s, pose) in arm.shapes.iter().zip(&poses) {
            if s.body == 0 {
                continue;
            }
            let (a, b) = (fk.frame_origin(s.body - 1), fk.frame_origin(s.body));
            for _ in 0..400 {
                let z = 2.0 * next() - 1.0;
                let phi = std::f64::consts::TAU * next();
                let r = (1.0 - z * z).sqrt();
                let d = Vector::new(r * phi.cos(), r * phi.sin(), z);
                let local_dir = pose.rotation.inverse() * d;
                let sp = s
                    .shape
                    .as_ref()
                    .as_support_map()
                    .map(|m| m.local_support_point(local_dir));
                let Some(sp) = sp else { continue };
                let w = vec_from_glam(*pose * sp);
                let c = closest_on_segment(&a, &b, &w);
                worst[s.body] = worst[s.body].max((w - c).norm());
            }
        }
    }
    for (k, w) in worst.iter().enumerate().skip(1) {
        println!(
            "body {k}: primitives reach {:.1} mm beyond its segment",
            w * 1e3
        );
    }
}
