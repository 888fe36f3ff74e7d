//! The active-set MPC step allocates nothing once its caches are warm (OpEn-style): a counting
//! global allocator watches 200 steps of the arc with obstacle points. It counts per thread:
//! the tests of this file run in parallel, and one's warm-up must not land in another's count.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use nalgebra::Vector3;
use twin::control::ikbench::{arc_reference, thesis_weights};
use twin::control::{IdealPlant, IkMpc, MpcInput, ObstaclePoints, Plant};
use twin::robot::{Chain, JointVector};

struct Counting;
thread_local! {
    // A const-initialised `Cell` needs no destructor and no allocation of its own.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

fn allocations() -> usize {
    ALLOCS.with(Cell::get)
}

fn count() {
    // `try_with`: the slot is gone while the thread's locals are torn down.
    let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        count();
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        count();
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn active_set_steps_do_not_allocate_once_warm() {
    let chain = Chain::mycobot280();
    let (q0, r) = arc_reference(&chain);
    let mut mpc = IkMpc::new(chain.clone(), thesis_weights(5)).unwrap();
    let mut plant = IdealPlant::at_rest(q0);
    let mut obs = ObstaclePoints::new();
    let mut counted = 0;
    let mut rows = 0;
    for k in 0..400 {
        let (q, qd) = plant.measure();
        // Obstacle points 4.5 cm from every link point, changing every step.
        let fk = chain.fk(&q);
        obs.clear();
        for link in 1..=6 {
            let d = Vector3::new((k as f64 * 0.1).cos(), (k as f64 * 0.1).sin(), 0.3).normalize();
            obs.push(link, fk.frame_origin(link) + d * 0.045).unwrap();
        }
        let inp = MpcInput {
            q,
            qd,
            qdd_prev: JointVector::zeros(),
            x_d: &r.x[k + 1..k + 6],
            xd_d: &r.xd[k + 1..k + 6],
            obstacles: &obs,
            d_i: 0.05,
            d_s: 0.04,
        };
        let before = allocations();
        let out = mpc.step(&inp).unwrap();
        let after = allocations();
        if k >= 200 {
            counted += after - before;
            rows += out.diag.obstacle_rows;
        }
        plant.apply(&out, 0.01);
    }
    assert!(rows > 0, "no obstacle rows were written");
    assert_eq!(counted, 0, "{counted} allocations in 200 warm steps");
}

/// The same for the elastic QP and its second solve (the run's defaults, relaxation on): three
/// observed points 1.25 cm from the flange, below it and on two sides, kept there step after
/// step, so that nearly every step relaxes.
#[test]
fn relaxed_steps_do_not_allocate_once_warm() {
    let chain = Chain::mycobot280();
    let (q0, _) = arc_reference(&chain);
    // Holding the start pose, which the points keep the flange from.
    let x = vec![chain.fk(&q0).ee_pose(); 5];
    let xd = vec![nalgebra::Vector6::zeros(); 5];
    let params = twin::sim::RunConfig::default().mpc;
    let mut mpc = IkMpc::new(chain.clone(), params).unwrap();
    let mut plant = IdealPlant::at_rest(q0);
    let mut obs = ObstaclePoints::new();
    let (mut counted, mut relaxed) = (0, 0);
    for k in 0..400 {
        let (q, qd) = plant.measure();
        let flange = chain.fk(&q).frame_origin(6);
        obs.clear();
        for d in [
            Vector3::new(0.0, 0.0, -0.0125),
            Vector3::new(0.0125, 0.0, 0.0),
            Vector3::new(0.0, 0.0125, 0.0),
        ] {
            obs.push(6, flange + d).unwrap();
        }
        let inp = MpcInput {
            q,
            qd,
            qdd_prev: JointVector::zeros(),
            x_d: &x,
            xd_d: &xd,
            obstacles: &obs,
            d_i: 0.05,
            d_s: 0.04,
        };
        let before = allocations();
        let out = mpc.step(&inp).unwrap();
        let after = allocations();
        if k >= 200 {
            counted += after - before;
            relaxed += usize::from(out.diag.relaxed);
        }
        plant.apply(&out, 0.01);
    }
    assert!(relaxed > 150, "only {relaxed} of 200 steps relaxed");
    assert_eq!(
        counted, 0,
        "{counted} allocations in 200 warm relaxed steps"
    );
}
