//! The physical tabletop on rapier3d (f32): a scene's desk (boxes after CALVIN's desk meshes),
//! mechanisms and blocks, and the robot as CALVIN's PyBullet runs it: a dynamic Panda whose
//! position motors lag, give way at 200 N·m and collide with everything ([`crate::robot`]).
//!
//! The arm follows IK solutions only as far as its motors and the scene let it: the joints and
//! the TCP in observations are measured, the targets are [`World::joint_targets`]. The oracle's
//! contact sets are physical for every link, as CALVIN's are.

use crate::camera::Camera;
use crate::euler::{euler_from_quaternion, quaternion_from_euler};
use crate::oracle::{ContactSet, ObjectInfo, Part, SceneInfo};
use crate::panda::{self, IkConfig, IkSolution, Joints, Panda, FINGER_MAX};
use crate::render::{push_box, render, render_over, Lighting, RgbdImage, StaticLayer, Triangle};
use crate::robot::{self, RobotBody};
use crate::scene::{self, Block, Layout, Scene, TableLink};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use std::sync::OnceLock;

/// Physics substeps per control step (240 Hz physics, 30 Hz control).
pub const SUBSTEPS: usize = 8;
/// Control period (s).
pub const CONTROL_DT: f64 = 1.0 / 30.0;
/// A collider pair counts as touching when a contact point is this close (m); rapier also keeps
/// speculative contacts further out, which PyBullet's "touching" does not count.
pub const CONTACT_DISTANCE: f32 = 1e-3;
/// Damping factor of the mechanisms' friction motors (N·s/m; capped at their 4 N).
const FRICTION_DAMPING: f32 = 1.0e4;
fn pose(iso: &Isometry3<f64>) -> Pose {
    let t = iso.translation.vector;
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        Vector::new(t.x as f32, t.y as f32, t.z as f32),
        Rotation::from_xyzw(q.i as f32, q.j as f32, q.k as f32, q.w as f32),
    )
}

fn isometry(p: &Pose) -> Isometry3<f64> {
    let (t, r) = (p.translation, p.rotation);
    Isometry3::from_parts(
        Translation3::new(t.x as f64, t.y as f64, t.z as f64),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w as f64, r.x as f64, r.y as f64, r.z as f64)),
    )
}

fn vec3(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

fn part_code(part: Part) -> u128 {
    match part {
        Part::Ground => 1,
        Part::Robot(link) => 100 + link as u128,
        Part::Table(link) => 200 + TableLink::ALL.iter().position(|&l| l == link).unwrap_or(0) as u128,
        Part::Block(b) => 300 + b.index() as u128,
    }
}

fn part_of(code: u128) -> Option<Part> {
    match code {
        1 => Some(Part::Ground),
        100..=115 => Some(Part::Robot((code - 100) as u8)),
        200..=207 => Some(Part::Table(TableLink::ALL[(code - 200) as usize])),
        300..=302 => Some(Part::Block(Block::ALL[(code - 300) as usize])),
        _ => None,
    }
}

/// A force-limited prismatic mechanism of the desk.
#[derive(Clone, Copy, Debug)]
struct Mechanism {
    body: RigidBodyHandle,
    /// World position of the body at joint value 0.
    origin: Vector3<f64>,
    /// World direction in which the joint value grows.
    axis: Vector3<f64>,
    range: f64,
}

/// An axis-aligned box given by its world-space [min, max] corners (spec §1.2 lists them so).
#[derive(Clone, Copy, Debug)]
pub struct Slab {
    /// Minimum corner.
    pub min: [f64; 3],
    /// Maximum corner.
    pub max: [f64; 3],
}

impl Slab {
    const fn new(min: [f64; 3], max: [f64; 3]) -> Self {
        Self { min, max }
    }
    /// The box moved by `dx` along x.
    pub fn shifted(&self, dx: f64) -> Slab {
        Slab::new([self.min[0] + dx, self.min[1], self.min[2]], [self.max[0] + dx, self.max[1], self.max[2]])
    }
    /// Centre.
    pub fn center(&self) -> Vector3<f64> {
        Vector3::new(self.min[0] + self.max[0], self.min[1] + self.max[1], self.min[2] + self.max[2]) / 2.0
    }
    /// Half extents.
    pub fn half(&self) -> Vector3<f64> {
        Vector3::new(self.max[0] - self.min[0], self.max[1] - self.min[1], self.max[2] - self.min[2]) / 2.0
    }
}

/// The desk's fixed boxes and which link each belongs to (scene D, world frame, after scaling;
/// [`desk_boxes`] places them for a scene).
pub const DESK: [(Slab, TableLink); 14] = [
    // Work surface (in front of and beside the cabinet floor) and legs.
    (Slab::new([-0.44, -0.18, 0.40], [0.44, 0.02, 0.44]), TableLink::Base),
    (Slab::new([-0.44, 0.02, 0.40], [-0.36, 0.16, 0.44]), TableLink::Base),
    (Slab::new([0.16, 0.02, 0.40], [0.44, 0.16, 0.44]), TableLink::Base),
    // The back wall behind the cabinet, full width.
    (Slab::new([-0.44, 0.16, 0.40], [0.44, 0.18, 0.628]), TableLink::Base),
    (Slab::new([-0.44, -0.18, 0.0], [-0.40, -0.148, 0.40]), TableLink::Base),
    (Slab::new([0.40, -0.18, 0.0], [0.44, -0.148, 0.40]), TableLink::Base),
    (Slab::new([-0.44, 0.148, 0.0], [-0.40, 0.18, 0.40]), TableLink::Base),
    (Slab::new([0.40, 0.148, 0.0], [0.44, 0.18, 0.40]), TableLink::Base),
    // The cabinet floor under the sliding door, open above (CALVIN's desk has no cabinet top).
    // Its top is 1 mm above the work surface: blocks inside rest at 0.461 as in CALVIN.
    (Slab::new([-0.36, 0.02, 0.40], [0.16, 0.16, 0.441]), TableLink::Plank),
    // The solid blocks left and right of the cabinet, behind their sloped fronts ([`SLOPES`]).
    (Slab::new([-0.44, 0.14, 0.44], [-0.36, 0.16, 0.628]), TableLink::Base),
    (Slab::new([0.16, 0.14, 0.44], [0.44, 0.16, 0.628]), TableLink::Base),
    // The back shelf over the cabinet's back edge, with the LED bar and the bulb on it.
    (Slab::new([-0.44, 0.128, 0.628], [0.44, 0.18, 0.648]), TableLink::Base),
    (Slab::new([-0.20, 0.14, 0.648], [-0.04, 0.18, 0.664]), TableLink::Led),
    (Slab::new([0.272, 0.132, 0.648], [0.328, 0.188, 0.698]), TableLink::Light),
];

/// Tilt (about x, rad) of the sloped fronts of the blocks beside the cabinet: 60° from the
/// horizontal, as the sliding door that runs in front of them.
pub const SLOPE_TILT: f64 = -std::f64::consts::FRAC_PI_6;

/// The sloped fronts left and right of the cabinet (CALVIN's desk mesh: from y 0.02 at the work
/// surface up to y 0.14 at the shelf): 5 cm slabs, given untilted about their centres.
pub const SLOPES: [Slab; 2] = [
    Slab::new([-0.44, 0.07665, 0.4114], [-0.36, 0.12665, 0.6514]),
    Slab::new([0.16, 0.07665, 0.4114], [0.44, 0.12665, 0.6514]),
];

/// The button's press plate (part of the desk; scene D's place, [`Layout::button_dx`] moves it).
pub const BUTTON_PLATE: Slab = Slab::new([-0.16, -0.16, 0.44], [-0.08, -0.08, 0.46]);
/// The switch housing (part of the desk; scene D's place, [`Layout::switch_dx`] moves it).
pub const SWITCH_HOUSING: Slab = Slab::new([0.24, 0.10, 0.495], [0.36, 0.113, 0.589]);

/// The desk's fixed boxes in `layout`'s scene, each with its tilt about x: [`DESK`] with the
/// cabinet, LED and bulb moved where the scene has them, the [`SLOPES`] beside the cabinet, then
/// the button plate and the switch housing.
pub fn desk_boxes(layout: &Layout) -> Vec<(Slab, f64, TableLink)> {
    let dx = layout.cabinet_dx;
    // What lies left of the cabinet ends at its left side, what lies right starts at its right.
    let left = |s: Slab| Slab::new(s.min, [s.max[0] + dx, s.max[1], s.max[2]]);
    let right = |s: Slab| Slab::new([s.min[0] + dx, s.min[1], s.min[2]], s.max);
    let mut out: Vec<(Slab, f64, TableLink)> = DESK
        .iter()
        .enumerate()
        .map(|(i, &(slab, link))| {
            let slab = match (i, link) {
                (1 | 9, _) => left(slab),
                (2 | 10, _) => right(slab),
                (8, _) => slab.shifted(dx),
                (_, TableLink::Led) => slab.shifted(layout.button_dx()),
                (_, TableLink::Light) => slab.shifted(layout.switch_dx()),
                _ => slab,
            };
            (slab, 0.0, link)
        })
        .collect();
    out.push((left(SLOPES[0]), SLOPE_TILT, TableLink::Base));
    out.push((right(SLOPES[1]), SLOPE_TILT, TableLink::Base));
    out.push((BUTTON_PLATE.shifted(layout.button_dx()), 0.0, TableLink::Base));
    out.push((SWITCH_HOUSING.shifted(layout.switch_dx()), 0.0, TableLink::Base));
    out
}

/// Strips the work surface is drawn as (a procedural wood grain; the physics sees one box).
const GRAIN_STRIPS: usize = 12;

/// How many strips a desk box is drawn as: the wide boards of the desk in [`GRAIN_STRIPS`].
fn grain_strips(part: Part, half: &Vector3<f64>) -> usize {
    if part == Part::Table(TableLink::Base) && half.x > 0.2 {
        GRAIN_STRIPS
    } else {
        1
    }
}

/// The tone of grain strip `i` of `wood`: planks of slightly different shades.
fn grain(wood: [f32; 3], i: usize) -> [f32; 3] {
    const SHADES: [f32; 5] = [1.0, 0.9, 1.07, 0.94, 1.03];
    wood.map(|c| (c * SHADES[i % SHADES.len()]).min(1.0))
}

/// The simulated tabletop.
pub struct World {
    layout: &'static Layout,
    physics: PhysicsWorld,
    arm: Panda,
    blocks: [RigidBodyHandle; 3],
    block_colliders: [ColliderHandle; 3],
    robot: RobotBody,
    slide: Mechanism,
    drawer: Mechanism,
    button: Mechanism,
    switch: Mechanism,
    gripper_action: f64,
    led: bool,
    lightbulb: bool,
    button_was_pressed: bool,
    /// The switch's own logical state (CALVIN's `Switch.state`): the bulb changes only when it does.
    switch_on: bool,
    /// How many of [`World::push_triangles`]' triangles come first from the fixed desk body's
    /// colliders (inserted first, never moved): the static camera's [`StaticLayer`].
    desk_triangles: usize,
    /// The static camera's view of those, made on the first render.
    static_layer: OnceLock<StaticLayer>,
}

impl World {
    /// Scene D at rest: mechanisms closed, lights off, the arm at q0 with the gripper open, and
    /// the blocks at `blocks` (centre, yaw) or, if `None`, at CALVIN's evaluation spots.
    pub fn new(blocks: Option<[([f64; 3], f64); 3]>) -> Self {
        Self::in_scene(Scene::D, blocks)
    }

    /// `scene` at rest, as [`World::new`] for scene D.
    pub fn in_scene(scene: Scene, blocks: Option<[([f64; 3], f64); 3]>) -> Self {
        let layout = scene.layout();
        let mut physics = PhysicsWorld::new();
        physics.gravity = Vector::new(0.0, 0.0, -9.8);
        let ip = &mut physics.integration_parameters;
        ip.dt = (CONTROL_DT / SUBSTEPS as f64) as f32;
        // Rapier integrates the arm's multibody and rebuilds its mass matrix once per solver
        // iteration, about half of a step's time at 8 iterations. One iteration of 8 PGS sweeps
        // (Bullet's own scheme: projected Gauss-Seidel, no substepping) solves the contacts as
        // well (the same expert success over 20 sampled seeds of every task and 300 CALVIN
        // chains as 8 x 1 and 4 x 2, and play attempts 59/63 against 4 x 2's 56/60 over 16
        // episodes) at 0.4 of 8 x 1's cost.
        ip.num_solver_iterations = 1;
        ip.num_internal_pgs_iterations = 8;
        // Stiffer contacts than rapier's default: fingers closing with CALVIN's 200 N would
        // otherwise sink millimetres into a squeezed block (spec §6.2's grasp probe).
        ip.contact_softness.natural_frequency = 120.0;
        // Recycled pairs keep stale contact distances (up to 5 cm off); the oracle needs them exact.
        ip.contact_recycling = false;

        let table_friction =
            |b: ColliderBuilder| b.friction(0.5).friction_combine_rule(CoefficientCombineRule::Multiply);
        let desk = physics.insert_body(RigidBodyBuilder::fixed());
        let ground = ColliderBuilder::cuboid(5.0, 5.0, 0.05).translation(Vector::new(0.0, 0.0, -0.05));
        physics.insert_collider(table_friction(ground).user_data(part_code(Part::Ground)), Some(desk));
        for (slab, tilt, link) in &desk_boxes(layout) {
            let (c, h) = (slab.center(), slab.half());
            let b = ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                .position(pose(&Isometry3::from_parts(
                    Translation3::from(c),
                    UnitQuaternion::from_axis_angle(&Vector3::x_axis(), *tilt),
                )))
                .user_data(part_code(Part::Table(*link)));
            physics.insert_collider(table_friction(b), Some(desk));
        }

        let mechanism = |physics: &mut PhysicsWorld,
                         link: TableLink,
                         origin: [f64; 3],
                         axis: [f64; 3],
                         range: f64,
                         mass: f32,
                         shapes: &[(Slab, f64)],
                         spring: bool| {
            let o = Vector3::from(origin);
            let axis = Vector3::from(axis).normalize();
            let body = physics.insert_body(
                RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .translation(Vector::new(o.x as f32, o.y as f32, o.z as f32)),
            );
            let total: f64 = shapes.iter().map(|(s, _)| s.half().product()).sum();
            for (slab, tilt) in shapes {
                // Slabs are given in the world at joint value 0; colliders live in the body frame.
                let (c, h) = (slab.center() - o, slab.half());
                let b = ColliderBuilder::cuboid(h.x as f32, h.y as f32, h.z as f32)
                    .position(pose(&Isometry3::from_parts(
                        Translation3::from(c),
                        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), *tilt),
                    )))
                    .mass(mass * (h.product() / total) as f32)
                    .user_data(part_code(Part::Table(link)));
                physics.insert_collider(table_friction(b), Some(body));
            }
            let a = Vector::new(axis.x as f32, axis.y as f32, axis.z as f32);
            let mut joint = PrismaticJointBuilder::new(a)
                .local_anchor1(Vector::new(o.x as f32, o.y as f32, o.z as f32))
                .local_anchor2(Vector::ZERO)
                .limits([0.0, range as f32])
                .motor_model(MotorModel::ForceBased)
                .motor_max_force(scene::JOINT_FRICTION_FORCE as f32)
                // Like the links of one URDF in PyBullet, a mechanism does not collide with its desk.
                .contacts_enabled(false);
            // PyBullet's velocity motor toward 0 with a force cap is Coulomb-like friction: it
            // holds the switch against gravity (2 N along its axis). A stiff damping factor gives
            // that; a soft one (50) let the switch creep down at 4 cm/s and turn the bulb off.
            joint = if spring {
                joint.motor_position(0.0, 400.0, 20.0)
            } else {
                joint.motor_velocity(0.0, FRICTION_DAMPING)
            };
            physics.impulse_joints.insert(desk, body, joint, true);
            Mechanism { body, origin: o, axis, range }
        };
        let sdx = layout.slide_dx();
        let slide = mechanism(
            &mut physics,
            TableLink::Slide,
            [layout.slide_x, 0.075, 0.5353],
            [-1.0, 0.0, 0.0],
            layout.slide_range,
            1.543,
            // A panel leaning back at 60°, covering the right compartment at 0; a handle at its front.
            &[
                (
                    Slab::new([-0.10, 0.065, 0.425], [0.18, 0.085, 0.645]).shifted(sdx),
                    60f64.to_radians() - std::f64::consts::FRAC_PI_2,
                ),
                // The handle: a 4.2 cm grip standing out in front of the panel's foot (CALVIN's
                // mesh: x 0.019-0.061, down to y -0.033 at z 0.48-0.55).
                (Slab::new([0.019, -0.033, 0.477], [0.061, 0.05, 0.55]).shifted(sdx), 0.0),
            ],
            false,
        );
        let ddx = layout.drawer_dx();
        let drawer = mechanism(
            &mut physics,
            TableLink::Drawer,
            [layout.drawer_x, 0.0, 0.32],
            [0.0, -1.0, 0.0],
            scene::DRAWER_RANGE,
            4.231,
            &[
                (Slab::new([-0.04, -0.20, 0.30], [0.40, 0.06, 0.32]).shifted(ddx), 0.0),
                (Slab::new([-0.04, -0.16, 0.32], [-0.02, 0.06, 0.395]).shifted(ddx), 0.0),
                (Slab::new([0.38, -0.16, 0.32], [0.40, 0.06, 0.395]).shifted(ddx), 0.0),
                (Slab::new([-0.02, 0.04, 0.32], [0.38, 0.06, 0.395]).shifted(ddx), 0.0),
                (Slab::new([-0.04, -0.20, 0.30], [0.40, -0.16, 0.395]).shifted(ddx), 0.0),
                // The handle: a 4 cm bar on a stem, graspable with the fingers closing along x.
                (Slab::new([0.16, -0.25, 0.33], [0.20, -0.215, 0.37]).shifted(ddx), 0.0),
                (Slab::new([0.17, -0.215, 0.345], [0.19, -0.20, 0.355]).shifted(ddx), 0.0),
            ],
            false,
        );
        let button = mechanism(
            &mut physics,
            TableLink::Button,
            [layout.button_x, -0.12, 0.46],
            [0.0, 0.0, -1.0],
            scene::BUTTON_RANGE,
            0.154,
            &[(
                Slab::new([-0.145, -0.145, 0.4605], [-0.095, -0.095, 0.484]).shifted(layout.button_dx()),
                0.0,
            )],
            true,
        );
        let switch = mechanism(
            &mut physics,
            TableLink::Switch,
            [layout.switch_x, 0.0609, 0.4949],
            [0.0, 0.5, 0.866],
            scene::SWITCH_RANGE,
            0.239,
            &[(Slab::new([0.28, 0.045, 0.50], [0.32, 0.099, 0.532]).shifted(layout.switch_dx()), 0.0)],
            false,
        );

        let spots = blocks.unwrap_or([
            ([0.05, -0.12, 0.46], 1.57),
            ([0.23, -0.12, 0.46], 0.0),
            ([0.10, 0.08, 0.46], 1.57),
        ]);
        let mut block_bodies = Vec::with_capacity(3);
        let mut block_colliders = Vec::with_capacity(3);
        for (blk, (p, yaw)) in Block::ALL.iter().zip(spots) {
            let s = layout.block_size(*blk);
            let body = physics.insert_body(RigidBodyBuilder::dynamic().can_sleep(false).pose(pose(
                &Isometry3::from_parts(
                    Translation3::new(p[0], p[1], p[2]),
                    UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
                ),
            )));
            let c = ColliderBuilder::cuboid((s[0] / 2.0) as f32, (s[1] / 2.0) as f32, (s[2] / 2.0) as f32)
                .mass(scene::BLOCK_MASS as f32)
                .friction(scene::BLOCK_FRICTION as f32)
                .friction_combine_rule(CoefficientCombineRule::Multiply)
                .user_data(part_code(Part::Block(*blk)));
            block_colliders.push(physics.insert_collider(c, Some(body)));
            block_bodies.push(body);
        }

        let arm = Panda::default();
        let robot = RobotBody::insert(&mut physics, &arm, &panda::q0(), part_code, |b, part| {
            // CALVIN's URDF: fingers µ 1.0, the rest of the robot 0.5; PyBullet multiplies.
            let mu = if matches!(part, Part::Robot(9) | Part::Robot(11)) { 1.0 } else { 0.5 };
            b.friction(mu).friction_combine_rule(CoefficientCombineRule::Multiply)
        });

        // Every collider so far is the desk's: the first boxes `push_triangles` emits.
        let desk_triangles: usize = physics
            .colliders
            .iter()
            .filter(|(_, c)| c.parent() == Some(desk))
            .filter_map(|(_, c)| {
                let h = c.shape().as_cuboid()?.half_extents;
                let half = Vector3::new(h.x as f64, h.y as f64, h.z as f64);
                Some(12 * grain_strips(part_of(c.user_data)?, &half))
            })
            .sum();
        let mut world = Self {
            layout,
            desk_triangles,
            static_layer: OnceLock::new(),
            physics,
            arm,
            blocks: [block_bodies[0], block_bodies[1], block_bodies[2]],
            block_colliders: [block_colliders[0], block_colliders[1], block_colliders[2]],
            robot,
            slide,
            drawer,
            button,
            switch,
            gripper_action: 1.0,
            led: false,
            lightbulb: false,
            button_was_pressed: false,
            switch_on: false,
        };
        // One physics step so that contacts exist, as CALVIN's reset does.
        world.physics.step();
        world
    }

    /// Put the scene into CALVIN's state vectors' state (velocities zero), then take one physics
    /// step as CALVIN's reset does. `robot_obs[7..14]` sets the joints, `robot_obs[6]` the opening
    /// width and `robot_obs[14]` the gripper command; the TCP entries are implied by the joints.
    /// The LED's button logic takes the LED's state, so the next press toggles it.
    pub fn set_state(&mut self, robot_obs: &[f64; 15], scene_obs: &[f64; 24]) {
        let q = Joints::from_column_slice(&robot_obs[7..14]);
        self.robot.teleport(&mut self.physics, &q, robot_obs[6] / 2.0);
        let bodies = &mut self.physics.bodies;
        for (m, value) in [self.slide, self.drawer, self.button, self.switch].iter().zip(&scene_obs[..4]) {
            let p = m.origin + m.axis * value.clamp(0.0, m.range);
            let b = &mut bodies[m.body];
            b.set_position(Pose::from_translation(Vector::new(p.x as f32, p.y as f32, p.z as f32)), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
        for blk in Block::ALL {
            let k = 6 + 6 * blk.index();
            let iso = Isometry3::from_parts(
                Translation3::new(scene_obs[k], scene_obs[k + 1], scene_obs[k + 2]),
                quaternion_from_euler(&Vector3::new(scene_obs[k + 3], scene_obs[k + 4], scene_obs[k + 5])),
            );
            let b = &mut bodies[self.blocks[blk.index()]];
            b.set_position(pose(&iso), true);
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(Vector::ZERO, true);
        }
        // HEAD's order (spec §1.4): lights first, then the button's logic copies its light.
        self.lightbulb = scene_obs[4] > 0.5;
        self.led = scene_obs[5] > 0.5;
        self.button_was_pressed = scene_obs[2] > scene::BUTTON_THRESHOLD;
        // CALVIN resets the switch's logic to OFF whatever its joint; the next step re-syncs it
        // (turning the bulb on if the lever is up), and a lit bulb with the lever down stays lit.
        self.switch_on = false;
        self.set_gripper(robot_obs[14]);
        self.physics.step();
    }

    /// The scene's layout.
    pub fn layout(&self) -> &'static Layout {
        self.layout
    }

    /// Advance one physics substep (1/240 s) without control (for settling).
    pub fn step_physics(&mut self) {
        self.physics.step();
    }

    /// Current arm joint angles (measured, as PyBullet's `getJointState` reads them).
    pub fn joints(&self) -> Joints {
        self.robot.joints(&self.physics)
    }

    /// World poses of the arm's link bodies (links 1-7) in the physics.
    pub fn link_poses(&self) -> [Isometry3<f64>; 7] {
        self.robot.link_poses(&self.physics)
    }

    /// The arm's motor targets: where the position motors are driving the joints.
    pub fn joint_targets(&self) -> Joints {
        self.robot.target()
    }

    /// The arm's kinematics.
    pub fn arm(&self) -> &Panda {
        &self.arm
    }

    /// Current TCP pose (from the measured joints, as CALVIN reads it off the `tcp` link).
    pub fn tcp(&self) -> Isometry3<f64> {
        self.arm.tcp(&self.joints())
    }

    /// Each finger's joint value (m, 0 closed to 0.04 open).
    pub fn finger_positions(&self) -> [f64; 2] {
        self.robot.finger_positions(&self.physics)
    }

    /// Gripper opening width (m): the sum of the finger joints.
    pub fn gripper_width(&self) -> f64 {
        self.finger_positions().iter().sum()
    }

    /// The last gripper command (+1 open, −1 close).
    pub fn gripper_action(&self) -> f64 {
        self.gripper_action
    }

    /// Command the gripper: > 0 opens (weakly), otherwise closes (strongly), as CALVIN binarises.
    pub fn set_gripper(&mut self, action: f64) {
        self.gripper_action = if action > 0.0 { 1.0 } else { -1.0 };
        if self.gripper_action > 0.0 {
            self.robot.set_fingers(FINGER_MAX, robot::OPEN_FORCE);
        } else {
            self.robot.set_fingers(0.0, robot::GRIP_FORCE);
        }
    }

    /// Aim the arm's position motors at joint angles `q_target` (clamped to CALVIN's limits) and
    /// run one control step: 8 substeps of PyBullet-style position control, then the
    /// button/switch logic.
    pub fn step_joints(&mut self, q_target: &Joints) {
        self.robot.set_target(q_target);
        self.control_step();
    }

    /// As [`World::step_joints`] with the targets unclipped: what CALVIN does with a joint action
    /// (`joint_rel`/`joint_abs` go to `control_motors` as given).
    pub fn step_joints_unclipped(&mut self, q_target: &Joints) {
        self.robot.set_target_unclipped(q_target);
        self.control_step();
    }

    /// One control step toward the motors' current targets.
    fn control_step(&mut self) {
        for _ in 0..SUBSTEPS {
            self.robot.servo(&mut self.physics);
            self.physics.step();
        }
        self.update_lights();
    }

    /// One control step toward the TCP pose `target` with gripper command `gripper`: IK
    /// warm-started from the measured joints, its solution the motors' target (CALVIN's
    /// `control_motors`; the motors cap each joint at 2 rad/s).
    pub fn step_tcp(&mut self, target: &Isometry3<f64>, gripper: f64) -> IkSolution {
        let sol = self.arm.solve_ik(target, &self.joints(), &IkConfig::default());
        self.set_gripper(gripper);
        self.step_joints(&sol.q);
        sol
    }

    fn update_lights(&mut self) {
        let pressed = self.joint(&self.button) > scene::BUTTON_THRESHOLD;
        if pressed && !self.button_was_pressed {
            self.led = !self.led;
        }
        self.button_was_pressed = pressed;
        // CALVIN's switch: its state follows the lever, and the bulb changes only on a change of
        // that state (so an inconsistent start, bulb on with the lever down, stays lit).
        let up = self.joint(&self.switch) > scene::SWITCH_THRESHOLD;
        if up != self.switch_on {
            self.switch_on = up;
            self.lightbulb = up;
        }
    }

    fn joint(&self, m: &Mechanism) -> f64 {
        let p = vec3(self.physics.bodies[m.body].translation());
        (p - m.origin).dot(&m.axis).clamp(0.0, m.range)
    }

    /// (slide, drawer, button, switch) joint values (m).
    pub fn mechanism_joints(&self) -> [f64; 4] {
        [
            self.joint(&self.slide),
            self.joint(&self.drawer),
            self.joint(&self.button),
            self.joint(&self.switch),
        ]
    }

    /// (lightbulb, LED) logical states.
    pub fn lights(&self) -> (bool, bool) {
        (self.lightbulb, self.led)
    }

    /// Pose of `block`'s centre.
    pub fn block_pose(&self, block: Block) -> Isometry3<f64> {
        isometry(self.physics.bodies[self.blocks[block.index()]].position())
    }

    /// Parts touching the collider `c` (contact points within [`CONTACT_DISTANCE`]).
    fn contacts_of(&self, c: ColliderHandle, into: &mut ContactSet) {
        for pair in self.physics.narrow_phase.contact_pairs_with(c) {
            let PairContacts::Rigid(rigid) = &pair.contacts else { continue };
            let touching =
                rigid.manifolds.iter().any(|m| m.points.iter().any(|p| p.dist <= CONTACT_DISTANCE));
            if !touching {
                continue;
            }
            let other = if pair.collider1 == c { pair.collider2 } else { pair.collider1 };
            if let Some(part) = self.physics.colliders.get(other).and_then(|o| part_of(o.user_data)) {
                into.insert(part);
            }
        }
    }

    /// Which robot link touches which other part now, as (robot part, other part) pairs: CALVIN's
    /// `robot_info["contacts"]` by link (allocates; for inspection, not for the hot path).
    pub fn robot_contact_pairs(&self) -> Vec<(Part, Part)> {
        let mut out = Vec::new();
        for &c in &self.robot.colliders {
            let Some(mine) = self.physics.colliders.get(c).and_then(|o| part_of(o.user_data)) else {
                continue;
            };
            let mut touching = ContactSet::EMPTY;
            self.contacts_of(c, &mut touching);
            for other in touching.without_robot().parts() {
                out.push((mine, other));
            }
        }
        out
    }

    /// Every visible surface as flat-coloured triangles, into `out` (cleared first; its capacity
    /// is reused): the colliders' boxes (the arm's links among them) coloured by part, lights lit
    /// by their state, and the robot's pedestal.
    pub fn push_triangles(&self, out: &mut Vec<Triangle>) {
        out.clear();
        for (_, c) in self.physics.colliders.iter() {
            let (Some(part), Some(cuboid)) = (part_of(c.user_data), c.shape().as_cuboid()) else { continue };
            let h = cuboid.half_extents;
            let color = match part {
                Part::Ground => [0.55, 0.55, 0.55],
                Part::Robot(link) if link < 8 => [0.92, 0.92, 0.92],
                Part::Robot(_) => [0.85, 0.85, 0.85],
                Part::Block(b) => b.color().map(|v| v as f32),
                Part::Table(TableLink::Base) => self.layout.wood,
                Part::Table(TableLink::Plank) => self.layout.wood.map(|v| v * 0.88),
                Part::Table(TableLink::Slide) => self.layout.front_wood.map(|v| (v * 1.15).min(1.0)),
                Part::Table(TableLink::Drawer) => self.layout.front_wood.map(|v| (v * 1.05).min(1.0)),
                Part::Table(TableLink::Button) | Part::Table(TableLink::Switch) => [0.15, 0.15, 0.15],
                Part::Table(TableLink::Led) => {
                    if self.led {
                        [0.0, 1.0, 0.0]
                    } else {
                        [1.0, 1.0, 1.0]
                    }
                }
                Part::Table(TableLink::Light) => {
                    if self.lightbulb {
                        [1.0, 1.0, 0.0]
                    } else {
                        [1.0, 1.0, 1.0]
                    }
                }
            };
            let half = Vector3::new(h.x as f64, h.y as f64, h.z as f64);
            let pose = isometry(c.position());
            let strips = grain_strips(part, &half);
            if strips == 1 {
                push_box(out, &pose, &half, color);
                continue;
            }
            // The wide desk boards as planks along x, each its own shade: together the same box.
            let w = half.x / strips as f64;
            for i in 0..strips {
                let centre = pose * Translation3::new(-half.x + w * (2 * i + 1) as f64, 0.0, 0.0);
                push_box(out, &centre, &Vector3::new(w, half.y, half.z), grain(color, i));
            }
        }
        // The pedestal under the base (visual only in CALVIN too).
        push_box(
            out,
            &Isometry3::translation(-0.39, -0.46, 0.12),
            &Vector3::new(0.13, 0.13, 0.12),
            [0.95, 0.95, 0.95],
        );
    }

    /// Render CALVIN's static and gripper cameras into `static_image` and `gripper_image`, reusing
    /// `triangles` as scratch space.
    pub fn render_cameras(
        &self,
        triangles: &mut Vec<Triangle>,
        static_image: &mut RgbdImage,
        gripper_image: &mut RgbdImage,
    ) {
        self.push_triangles(triangles);
        let lighting = Lighting::default();
        // The desk never moves: the static camera draws only the rest over its stored view (the
        // same image bit for bit; the lights' colours come from this frame's triangles).
        let desk = &triangles[..self.desk_triangles];
        let layer = self.static_layer.get_or_init(|| StaticLayer::new(&Camera::static_camera(), desk));
        render_over(layer, triangles, &lighting, static_image);
        let hand = self.arm.frames(&self.joints()).hand;
        render(&Camera::gripper_camera(&hand), triangles, &lighting, gripper_image);
    }

    /// CALVIN's 15-D `robot_obs`: TCP position and Euler angles, gripper opening width, the seven
    /// arm joints, the last gripper command.
    pub fn robot_obs(&self) -> [f64; 15] {
        let tcp = self.tcp();
        let e = euler_from_quaternion(&tcp.rotation);
        let p = tcp.translation.vector;
        let mut o = [0.0; 15];
        o[..3].copy_from_slice(p.as_slice());
        o[3..6].copy_from_slice(e.as_slice());
        o[6] = self.gripper_width();
        o[7..14].copy_from_slice(self.joints().as_slice());
        o[14] = self.gripper_action;
        o
    }

    /// CALVIN's 24-D `scene_obs`: slide, drawer, button and switch joints, bulb and LED states, then
    /// each block's position and Euler angles (red, blue, pink).
    pub fn scene_obs(&self) -> [f64; 24] {
        let mut o = [0.0; 24];
        o[..4].copy_from_slice(&self.mechanism_joints());
        o[4] = f64::from(u8::from(self.lightbulb));
        o[5] = f64::from(u8::from(self.led));
        for b in Block::ALL {
            let iso = self.block_pose(b);
            let k = 6 + 6 * b.index();
            o[k..k + 3].copy_from_slice(iso.translation.vector.as_slice());
            o[k + 3..k + 6].copy_from_slice(euler_from_quaternion(&iso.rotation).as_slice());
        }
        o
    }

    /// The oracle's snapshot of the scene now.
    pub fn scene_info(&self) -> SceneInfo {
        let blocks = Block::ALL.map(|b| {
            let body = &self.physics.bodies[self.blocks[b.index()]];
            let iso = isometry(body.position());
            let mut contacts = ContactSet::EMPTY;
            self.contacts_of(self.block_colliders[b.index()], &mut contacts);
            ObjectInfo {
                pos: iso.translation.vector,
                orn: iso.rotation,
                lin_vel: vec3(body.linvel()),
                ang_vel: vec3(body.angvel()),
                contacts,
            }
        });
        let mut robot_contacts = ContactSet::EMPTY;
        for &c in &self.robot.colliders {
            self.contacts_of(c, &mut robot_contacts);
        }
        // The robot's own parts touching each other are not contacts with something else.
        let robot_contacts = robot_contacts.without_robot();
        let [slide, drawer, button, switch] = self.mechanism_joints();
        SceneInfo {
            blocks,
            slide,
            drawer,
            button,
            switch,
            lightbulb: self.lightbulb,
            led: self.led,
            robot_contacts,
            scene: self.layout.scene,
        }
    }
}
