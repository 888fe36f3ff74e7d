//! The physics plant: the arm as a Rapier multibody (fixed base, gravity, one revolute joint per
//! URDF joint with a servo-like motor), the obstacles as kinematic bodies and the ground as a
//! fixed one. Contacts are physical: when the controller fails, the arm hits things.
//!
//! Each joint's motor tracks a position and velocity set-point with a stiff PD law limited to
//! the URDF effort (Rapier's force-based motor, solved implicitly). One [`Plant::step`] advances
//! one control period T_s in `substeps` pipeline steps; within it the set-point moves from the
//! previous one to the new one along the cubic Hermite curve their positions and velocities
//! define (as a servo's trajectory interpolator does), starting at the measured joint state: from
//! the previous set-point, a tracking offset re-entered the curve as an extra acceleration of
//! offset / T_s² (1e-4 rad → 2 rad/s²), which the MPC then compounded.
//!
//! **Tracking without a velocity ratchet** (the defaults). Rapier's implicit motor drives the
//! velocity at the end of a substep to `target_vel + erp·(target_pos − pos)`, with `pos` read at
//! the substep's start, and integrates the position with that velocity. So the curve is
//! followed exactly when each substep's motor gets the curve's position at the substep's start
//! and its mean velocity over the substep,
//! one solver iteration per substep (the constraint is rebuilt from the moved position in each
//! further one) and enough PGS iterations for the six coupled motors and the joints' Coulomb
//! friction to converge (`pgs_iterations = 30`; with 8 a held arm jitters at 1e-3 rad/s, with
//! 30 at 4e-6). The encoder velocity is the second-order backward difference of the last three
//! substep positions, exact under the step's constant acceleration;
//! the last substep's mean lags by h/2, and since each step's curve starts at the measured
//! state the arm then lost a·h/2 of velocity per step. Measured against a commanded
//! 12.75 rad/s² held for 24 steps (`examples/servo_accel.rs`), the joints reach
//! 12.73–12.75 rad/s² with 5 substeps; the previous scheme (10 substeps of two solver
//! iterations, the set-point read mid-substep, the velocity over the last substep) gave
//! 12.0–13.8 with 10 substeps and 11.1–22.3 with 5, the error growing with the velocity.
//! Five pipeline steps of one solver iteration compute the multibody's mass matrix 5 times per
//! control step instead of 20.
//!
//! The multibody is built by hand from the [`Chain`] (rapier3d-urdf is f32-only): a dynamic body
//! per link with the URDF mass properties and primitive colliders (density 0), joint frames
//! `origin · R` and `R` with R taking the joint's X axis to the URDF axis, so body k's pose is the
//! chain's FK. Contacts between adjacent links are disabled (they overlap at every joint).

use nalgebra::Vector3;
use rapier3d_f64::prelude::*;
use serde::{Deserialize, Serialize};

use super::geometry::{iso_to_pose, pose_to_iso, primitive_shape, robot_shape, vec_to_glam};
use super::obstacle::Obstacle;
use crate::robot::{Chain, Iso, JointVector, N_JOINTS};
use crate::{Error, Result};

/// Physics configuration; the defaults met the tracking requirement (see the README).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhysicsParams {
    /// One plant step = one control period T_s [s] (Table 4.3: 0.01 s).
    pub control_period: f64,
    /// Rapier pipeline steps per control period (each of T_s / substeps).
    pub substeps: usize,
    /// Rapier solver iterations per pipeline step.
    pub solver_iterations: usize,
    /// Rapier's internal PGS iterations per solver iteration.
    pub pgs_iterations: usize,
    /// Motor stiffness k [N·m/rad] (force-based PD).
    pub motor_stiffness: f64,
    /// Motor damping c [N·m·s/rad].
    pub motor_damping: f64,
    /// Maximum motor torque per joint [N·m]; `None`: the URDF effort limits.
    pub max_torque: Option<[f64; N_JOINTS]>,
    /// Gravity along −z [m/s²].
    pub gravity: f64,
    /// Contact friction coefficient of every collider.
    pub contact_friction: f64,
    /// Rapier's length unit [m]: scales its contact tolerances (allowed penetration 0.005 and
    /// prediction distance 0.02 length units); 0.1 suits a 30 cm arm.
    pub length_unit: f64,
}

impl Default for PhysicsParams {
    fn default() -> Self {
        PhysicsParams {
            control_period: 0.01,
            substeps: 5,
            solver_iterations: 1,
            pgs_iterations: 30,
            motor_stiffness: 1e5,
            motor_damping: 300.0,
            max_torque: None,
            gravity: 9.81,
            contact_friction: 0.5,
            length_unit: 0.1,
        }
    }
}

impl PhysicsParams {
    /// Checks every field; names the first bad one.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(
                    format!("physics.{name}"),
                    format!("{v} must be a positive number"),
                ))
            }
        };
        pos("control_period", self.control_period)?;
        pos("motor_stiffness", self.motor_stiffness)?;
        pos("length_unit", self.length_unit)?;
        if !(self.motor_damping.is_finite() && self.motor_damping >= 0.0) {
            return Err(Error::invalid(
                "physics.motor_damping",
                format!("{} must be ≥ 0", self.motor_damping),
            ));
        }
        if !(self.gravity.is_finite()
            && self.contact_friction.is_finite()
            && self.contact_friction >= 0.0)
        {
            return Err(Error::invalid(
                "physics.gravity/contact_friction",
                "must be finite (friction ≥ 0)",
            ));
        }
        if self.substeps == 0 || self.solver_iterations == 0 || self.pgs_iterations == 0 {
            return Err(Error::invalid(
                "physics.substeps/solver_iterations/pgs_iterations",
                "must be at least 1",
            ));
        }
        if let Some(t) = &self.max_torque {
            for (i, &v) in t.iter().enumerate() {
                pos(&format!("max_torque[{i}]"), v)?;
            }
        }
        Ok(())
    }
}

/// What a collider belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Owner {
    /// Arm body 0..=6.
    Link(usize),
    /// Obstacle index in the world's list.
    Obstacle(usize),
    /// The ground plane.
    Ground,
}

const TAG_LINK: u128 = 1 << 64;
const TAG_OBSTACLE: u128 = 2 << 64;
const TAG_GROUND: u128 = 3 << 64;

fn owner_of(user_data: u128) -> Option<Owner> {
    let idx = (user_data & u64::MAX as u128) as usize;
    match user_data >> 64 {
        1 => Some(Owner::Link(idx)),
        2 => Some(Owner::Obstacle(idx)),
        3 => Some(Owner::Ground),
        _ => None,
    }
}

/// A contact the narrow phase reports for an arm body.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// The arm body (0..=6).
    pub body: usize,
    /// What it touches (an obstacle, the ground, or a non-adjacent arm body).
    pub other: Owner,
    /// Signed distance of the deepest contact point [m] (negative = penetration).
    pub depth: f64,
}

/// The Rapier plant.
pub struct Plant {
    params: PhysicsParams,
    world: PhysicsWorld,
    link_bodies: [RigidBodyHandle; N_JOINTS + 1],
    joints: [MultibodyJointHandle; N_JOINTS],
    /// Index of each joint's velocity in the multibody's generalised velocity.
    dof: [usize; N_JOINTS],
    /// Multibody link id of each joint's child body.
    link_ids: [usize; N_JOINTS],
    obstacles: Vec<Obstacle>,
    obstacle_bodies: Vec<RigidBodyHandle>,
    /// Set-point at the start of the current control step, and the one to reach at its end.
    sp_prev: (JointVector, JointVector),
    /// Whether `sp_next` was set since the last step.
    sp_fresh: bool,
    sp_next: (JointVector, JointVector),
    /// Joint velocity measured from the last substeps at the end of the last step (see
    /// [`Plant::joint_state`]); stored, not derived from `q_hist` on demand, so that it is
    /// exactly zero at rest after a teleport (3q − 4q + q need not round to 0).
    qd: JointVector,
    /// Joint positions after the last three substeps, newest first.
    q_hist: [JointVector; 3],
    time: f64,
}

fn mat3_to_glam(m: &nalgebra::Matrix3<f64>) -> rapier3d_f64::math::Matrix {
    rapier3d_f64::math::Matrix::from_cols(
        vec_to_glam(&m.column(0).into_owned()),
        vec_to_glam(&m.column(1).into_owned()),
        vec_to_glam(&m.column(2).into_owned()),
    )
}

/// An empty Rapier world with gravity and the integration settings of `params` (one pipeline
/// step = T_s / substeps).
fn new_world(params: &PhysicsParams) -> PhysicsWorld {
    let mut world = PhysicsWorld::new();
    world.gravity = Vector::new(0.0, 0.0, -params.gravity);
    world.integration_parameters.dt = params.control_period / params.substeps as f64;
    world.integration_parameters.num_solver_iterations = params.solver_iterations;
    world.integration_parameters.num_internal_pgs_iterations = params.pgs_iterations;
    world.integration_parameters.length_unit = params.length_unit;
    world.integration_parameters.contact_recycling = false;
    world
}

/// The arm's bodies at the FK of `q`: body 0 fixed, 1..=6 dynamic with the URDF mass properties,
/// each with its primitive colliders (density 0, tagged with the link index).
fn add_arm_bodies(
    world: &mut PhysicsWorld,
    chain: &Chain,
    params: &PhysicsParams,
    q: &JointVector,
) -> Result<[RigidBodyHandle; N_JOINTS + 1]> {
    let fk = chain.fk(q);
    // Bodies: 0 fixed, 1..=6 dynamic.
    let mut link_bodies = Vec::with_capacity(N_JOINTS + 1);
    for (k, body) in chain.bodies.iter().enumerate() {
        let pose = iso_to_pose(&fk.bodies[k]);
        let rb = if k == 0 {
            RigidBodyBuilder::fixed().pose(pose)
        } else {
            let inertial = body.inertial.as_ref().ok_or_else(|| Error::Chain {
                origin: chain.origin.clone(),
                message: format!(
                    "link '{}' has no <inertial>: the physics needs mass properties",
                    body.name
                ),
            })?;
            if inertial.mass.is_nan() || inertial.mass <= 0.0 {
                return Err(Error::Chain {
                    origin: chain.origin.clone(),
                    message: format!(
                        "link '{}' has mass {} kg: the physics needs a positive mass",
                        body.name, inertial.mass
                    ),
                });
            }
            RigidBodyBuilder::dynamic()
                .pose(pose)
                .can_sleep(false)
                .additional_mass_properties(MassProperties::with_inertia_matrix(
                    vec_to_glam(&inertial.com),
                    inertial.mass,
                    mat3_to_glam(&inertial.inertia),
                ))
        };
        let h = world.bodies.insert(rb);
        for (i, c) in body.collisions.iter().enumerate() {
            let (shape, fix, _) =
                robot_shape(&c.shape, &format!("link '{}' collision {i}", body.name))?;
            let col = ColliderBuilder::new(shape)
                .position(iso_to_pose(&(c.pose * fix)))
                .density(0.0)
                .friction(params.contact_friction)
                .user_data(TAG_LINK | k as u128);
            world
                .colliders
                .insert_with_parent(col, h, &mut world.bodies);
        }
        link_bodies.push(h);
    }
    link_bodies.try_into().map_err(|v: Vec<_>| {
        Error::Internal(format!(
            "the arm has {} bodies, the plant needs seven",
            v.len()
        ))
    })
}

/// The arm's multibody: one revolute joint per URDF joint (frames `origin · R` and `R`, R taking
/// X to the joint axis) with its limits and a force-based motor holding `q`, limited to the
/// effort (`physics.max_torque` or the URDF's).
fn build_arm_multibody(
    world: &mut PhysicsWorld,
    chain: &Chain,
    link_bodies: &[RigidBodyHandle; N_JOINTS + 1],
    params: &PhysicsParams,
    q: &JointVector,
) -> Result<[MultibodyJointHandle; N_JOINTS]> {
    let mut joints = Vec::with_capacity(N_JOINTS);
    for (k, j) in chain.joints.iter().enumerate() {
        let axis = vec_to_glam(&j.axis.into_inner());
        let r = Pose::from_rotation(Rotation::from_rotation_arc(Vector::X, axis));
        let frame1 = iso_to_pose(&j.origin) * r;
        let effort = match &params.max_torque {
            Some(t) => t[k],
            None => j.limits.effort.ok_or_else(|| Error::Chain {
                origin: chain.origin.clone(),
                message: format!(
                    "joint '{}' has no effort limit: give physics.max_torque",
                    j.name
                ),
            })?,
        };
        let mut gj = GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES)
            .local_frame1(frame1)
            .local_frame2(r)
            .contacts_enabled(false)
            .build();
        if j.limits.lower.is_finite() && j.limits.upper.is_finite() {
            gj.set_limits(JointAxis::AngX, [j.limits.lower, j.limits.upper]);
        }
        gj.set_motor_model(JointAxis::AngX, MotorModel::ForceBased);
        gj.set_motor(
            JointAxis::AngX,
            q[k],
            0.0,
            params.motor_stiffness,
            params.motor_damping,
        );
        gj.set_motor_max_force(JointAxis::AngX, effort);
        let h = world
            .multibody_joints
            .insert(link_bodies[k], link_bodies[k + 1], gj, true)
            .ok_or_else(|| Error::Internal(format!("joint '{}': invalid multibody", j.name)))?;
        joints.push(h);
    }
    joints.try_into().map_err(|v: Vec<_>| {
        Error::Internal(format!(
            "the arm has {} joints, the plant needs six",
            v.len()
        ))
    })
}

/// The ground: a fixed slab whose top face is the plane z = `ground_z`.
fn add_ground(world: &mut PhysicsWorld, ground_z: f64, params: &PhysicsParams) {
    let ground = world
        .bodies
        .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, ground_z - 0.5)));
    world.colliders.insert_with_parent(
        ColliderBuilder::cuboid(5.0, 5.0, 0.5)
            .friction(params.contact_friction)
            .user_data(TAG_GROUND),
        ground,
        &mut world.bodies,
    );
}

/// The obstacles at t = 0: kinematic bodies when they move, fixed ones otherwise. Rapier keeps
/// every kinematic body active, moving its colliders and refreshing their bounding boxes in
/// every substep even when it stands still (cluttered's 16 obstacles: a sixth of the physics
/// step); contacts with a fixed body are the same as with a kinematic one at rest.
fn add_obstacles(
    world: &mut PhysicsWorld,
    obstacles: &[Obstacle],
    params: &PhysicsParams,
) -> Vec<RigidBodyHandle> {
    let mut obstacle_bodies = Vec::with_capacity(obstacles.len());
    for (i, o) in obstacles.iter().enumerate() {
        let builder = if o.is_moving() {
            RigidBodyBuilder::kinematic_position_based()
        } else {
            RigidBodyBuilder::fixed()
        };
        let h = world
            .bodies
            .insert(builder.pose(iso_to_pose(&o.pose_at(0.0))));
        for p in &o.parts {
            let (shape, fix) = primitive_shape(&p.primitive);
            world.colliders.insert_with_parent(
                ColliderBuilder::new(shape)
                    .position(iso_to_pose(&(p.pose * fix)))
                    .friction(params.contact_friction)
                    .user_data(TAG_OBSTACLE | i as u128),
                h,
                &mut world.bodies,
            );
        }
        obstacle_bodies.push(h);
    }
    obstacle_bodies
}

impl Plant {
    /// Builds the plant for `chain` among `obstacles` (at t = 0) over the ground at `ground_z`,
    /// with the arm at `q` at rest.
    pub fn new(
        chain: &Chain,
        obstacles: &[Obstacle],
        ground_z: f64,
        params: &PhysicsParams,
        q: &JointVector,
    ) -> Result<Plant> {
        params.validate()?;
        chain.check_configuration(q.as_slice())?;
        let mut world = new_world(params);
        let link_bodies = add_arm_bodies(&mut world, chain, params, q)?;
        let joints = build_arm_multibody(&mut world, chain, &link_bodies, params, q)?;
        add_ground(&mut world, ground_z, params);
        let obstacle_bodies = add_obstacles(&mut world, obstacles, params);

        let mut plant = Plant {
            params: params.clone(),
            world,
            link_bodies,
            joints,
            dof: [0; N_JOINTS],
            link_ids: [0; N_JOINTS],
            obstacles: obstacles.to_vec(),
            obstacle_bodies,
            sp_prev: (*q, JointVector::zeros()),
            sp_fresh: false,
            sp_next: (*q, JointVector::zeros()),
            qd: JointVector::zeros(),
            q_hist: [*q; 3],
            time: 0.0,
        };
        plant.settle_root();
        plant.link_ids = std::array::from_fn(|k| {
            plant
                .world
                .multibody_joints
                .get(plant.joints[k])
                .expect("joint exists")
                .1
        });
        plant.map_dofs()?;
        // The URDF `<dynamics>` damping and friction of the joints.
        plant.add_joint_dynamics(chain);
        plant.teleport(q);
        Ok(plant)
    }

    /// The URDF joints' viscous damping and Coulomb friction, added to the multibody's DOFs.
    fn add_joint_dynamics(&mut self, chain: &Chain) {
        let dof = self.dof;
        let (mb, _) = self.multibody_mut();
        for (k, j) in chain.joints.iter().enumerate() {
            let d = dof[k];
            mb.damping_mut()[d] += j.damping;
            mb.frictions_mut()[d] = j.friction;
        }
    }

    /// The plant of an instantiated scene, the arm at the scenario's q_init at rest.
    pub fn for_world(chain: &Chain, world: &super::World, params: &PhysicsParams) -> Result<Plant> {
        Plant::new(
            chain,
            &world.obstacles,
            world.scenario.ground_z,
            params,
            &world.scenario.q_init,
        )
    }

    /// Resolves the fixed root (the multibody reads 12 extra DOFs until then).
    fn settle_root(&mut self) {
        let h = self.joints[0];
        let bodies = &self.world.bodies;
        if let Some((mb, _)) = self.world.multibody_joints.get_mut(h) {
            mb.forward_kinematics(bodies, true);
        }
    }

    fn multibody_mut(&mut self) -> (&mut Multibody, usize) {
        self.world
            .multibody_joints
            .get_mut(self.joints[0])
            .expect("the arm's multibody exists")
    }

    fn multibody(&self) -> &Multibody {
        self.world
            .multibody_joints
            .get(self.joints[0])
            .expect("the arm's multibody exists")
            .0
    }

    fn link_id(&self, k: usize) -> usize {
        self.link_ids[k]
    }

    /// Finds which generalised-velocity entry belongs to each joint.
    fn map_dofs(&mut self) -> Result<()> {
        let ids = self.link_ids;
        let (mb, _) = self.multibody_mut();
        if mb.ndofs() != N_JOINTS {
            return Err(Error::Internal(format!(
                "the arm multibody has {} degrees of freedom, expected {N_JOINTS}",
                mb.ndofs()
            )));
        }
        let mut dof = [usize::MAX; N_JOINTS];
        for i in 0..N_JOINTS {
            mb.generalized_velocity_mut().fill(0.0);
            mb.generalized_velocity_mut()[i] = 1.0;
            for (k, &id) in ids.iter().enumerate() {
                let link = mb.link(id).expect("link exists");
                if mb.joint_velocity(link)[0] == 1.0 {
                    dof[k] = i;
                }
            }
        }
        mb.generalized_velocity_mut().fill(0.0);
        if dof.contains(&usize::MAX) {
            return Err(Error::Internal(
                "cannot map the multibody's joint DOFs".into(),
            ));
        }
        self.dof = dof;
        Ok(())
    }

    /// The plant's settings.
    pub fn params(&self) -> &PhysicsParams {
        &self.params
    }

    /// Simulated time [s].
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Puts the arm at `q` at rest (no dynamics) and makes the motors hold it.
    pub fn teleport(&mut self, q: &JointVector) {
        let ids = self.link_ids;
        let dof = self.dof;
        let h = self.joints[0];
        let (mb, _) = self
            .world
            .multibody_joints
            .get_mut(h)
            .expect("the arm's multibody exists");
        let mut disp = vec![0.0; mb.ndofs()];
        for (k, &id) in ids.iter().enumerate() {
            let cur = mb.link(id).expect("link").joint.coords()[3];
            disp[dof[k]] = q[k] - cur;
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&self.world.bodies, false);
        mb.update_rigid_bodies(&mut self.world.bodies, true);
        let poses: Vec<(RigidBodyHandle, Pose)> = mb
            .links()
            .map(|l| (l.rigid_body_handle(), *l.local_to_world()))
            .collect();
        for (hb, p) in poses {
            if let Some(b) = self.world.bodies.get_mut(hb) {
                b.set_position(p, true);
                if b.is_dynamic() {
                    b.set_linvel(Vector::ZERO, true);
                    b.set_angvel(AngVector::ZERO, true);
                }
            }
        }
        self.sp_prev = (*q, JointVector::zeros());
        self.sp_next = self.sp_prev;
        self.qd = JointVector::zeros();
        self.q_hist = [*q; 3];
        self.apply_motor_targets(q, &JointVector::zeros());
    }

    /// The set-point to reach at the end of the next control step: joint positions [rad] and
    /// velocities [rad/s]. Call once per step; without a new call the arm holds the last one.
    pub fn set_setpoint(&mut self, q: &JointVector, qd: &JointVector) {
        self.sp_next = (*q, *qd);
        self.sp_fresh = true;
    }

    fn apply_motor_targets(&mut self, q: &JointVector, qd: &JointVector) {
        let (k_p, k_d) = (self.params.motor_stiffness, self.params.motor_damping);
        let ids = self.link_ids;
        let (mb, _) = self.multibody_mut();
        for (k, &id) in ids.iter().enumerate() {
            let link = mb.link_mut(id).expect("link");
            link.joint
                .data
                .set_motor(JointAxis::AngX, q[k], qd[k], k_p, k_d);
        }
    }

    /// Advances one control period: the motors follow the Hermite interpolation from the
    /// previous set-point to the new one, the obstacles move along their motion.
    pub fn step(&mut self) {
        let n = self.params.substeps;
        let t_s = self.params.control_period;
        let h = t_s / n as f64;
        // A hold (no new set-point this step) keeps the target still: starting it at the
        // measured state would feed the encoder's velocity back into the hold every step.
        let (p0, v0) = if self.sp_fresh {
            self.joint_state()
        } else {
            self.sp_prev
        };
        let (p1, v1) = self.sp_next;
        // The curve's position at the current substep's start (for the mean velocity).
        let mut q_start = hermite(&p0, &v0, &p1, &v1, 0.0, t_s).0;
        for i in 0..n {
            let (q_end, _) = hermite(&p0, &v0, &p1, &v1, (i + 1) as f64 / n as f64, t_s);
            let qd = (q_end - q_start) / h;
            self.apply_motor_targets(&q_start, &qd);
            q_start = q_end;
            let t_end = self.time + (i + 1) as f64 * h;
            for (o, &b) in self.obstacles.iter().zip(&self.obstacle_bodies) {
                if o.is_moving() {
                    if let Some(rb) = self.world.bodies.get_mut(b) {
                        rb.set_next_kinematic_position(iso_to_pose(&o.pose_at(t_end)));
                    }
                }
            }
            self.world.step();
            self.q_hist = [self.joint_positions(), self.q_hist[0], self.q_hist[1]];
        }
        let [q0, q1, q2] = &self.q_hist;
        // The second-order backward difference: exact under the step's constant acceleration
        // (the first-order one lags by h/2; with one substep q₋₂ belongs to the step before).
        self.qd = (q0 * 3.0 - q1 * 4.0 + q2) / (2.0 * h);
        self.time += t_s;
        self.sp_prev = self.sp_next;
        self.sp_fresh = false;
    }

    /// Joint positions [rad] of the simulated arm.
    pub fn joint_positions(&self) -> JointVector {
        let mb = self.multibody();
        JointVector::from_fn(|k, _| mb.link(self.link_id(k)).expect("link").joint.coords()[3])
    }

    /// Joint positions [rad] and velocities [rad/s] of the simulated arm. The velocity is
    /// estimated from the positions of the last substeps, as an encoder would measure it (see
    /// [`Plant::step`]): Rapier's own generalised velocity carries the
    /// solver's position-correction bias (a steady ~0.01 rad/s on a joint held against gravity
    /// that does not move).
    pub fn joint_state(&self) -> (JointVector, JointVector) {
        (self.joint_positions(), self.qd)
    }

    /// Rapier's generalised joint velocities [rad/s] (solver bias included; see
    /// [`Plant::joint_state`]).
    pub fn solver_velocities(&self) -> JointVector {
        let mb = self.multibody();
        JointVector::from_fn(|k, _| mb.generalized_velocity()[self.dof[k]])
    }

    /// World poses of the bodies 0..=6 (same numbering as `Fk::bodies`).
    pub fn link_poses(&self) -> [Iso; N_JOINTS + 1] {
        std::array::from_fn(|k| pose_to_iso(self.world.bodies[self.link_bodies[k]].position()))
    }

    /// World position of an obstacle's frame in the physics [m].
    pub fn obstacle_position(&self, i: usize) -> Option<Vector3<f64>> {
        self.obstacle_bodies
            .get(i)
            .map(|&b| super::geometry::vec_from_glam(self.world.bodies[b].translation()))
    }

    /// Contacts of arm bodies the narrow phase reports after the last step (touching or
    /// penetrating: deepest point at distance ≤ `max_depth`).
    pub fn contacts(&self, max_depth: f64, out: &mut Vec<Contact>) {
        out.clear();
        for pair in self.world.narrow_phase.contact_pairs() {
            if !pair.has_any_active_contact() {
                continue;
            }
            let Some((_, c)) = pair.find_deepest_contact() else {
                continue;
            };
            if c.dist > max_depth {
                continue;
            }
            let (Some(c1), Some(c2)) = (
                self.world.colliders.get(pair.collider1),
                self.world.colliders.get(pair.collider2),
            ) else {
                continue;
            };
            let (Some(o1), Some(o2)) = (owner_of(c1.user_data), owner_of(c2.user_data)) else {
                continue;
            };
            let (body, other) = match (o1, o2) {
                (Owner::Link(a), other) => (a, other),
                (other, Owner::Link(b)) => (b, other),
                _ => continue,
            };
            out.push(Contact {
                body,
                other,
                depth: c.dist,
            });
        }
    }
}

/// Cubic Hermite interpolation between (p0, v0) at s = 0 and (p1, v1) at s = 1 over a step of
/// `t` seconds: position and velocity at fraction `s`.
pub fn hermite(
    p0: &JointVector,
    v0: &JointVector,
    p1: &JointVector,
    v1: &JointVector,
    s: f64,
    t: f64,
) -> (JointVector, JointVector) {
    let s2 = s * s;
    let s3 = s2 * s;
    let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
    let h10 = s3 - 2.0 * s2 + s;
    let h01 = -2.0 * s3 + 3.0 * s2;
    let h11 = s3 - s2;
    let d00 = 6.0 * s2 - 6.0 * s;
    let d10 = 3.0 * s2 - 4.0 * s + 1.0;
    let d01 = -6.0 * s2 + 6.0 * s;
    let d11 = 3.0 * s2 - 2.0 * s;
    let q = p0 * h00 + v0 * (h10 * t) + p1 * h01 + v1 * (h11 * t);
    let qd = (p0 * d00 + p1 * d01) / t + v0 * d10 + v1 * d11;
    (q, qd)
}
