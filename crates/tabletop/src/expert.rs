//! Scripted experts: for each task a plan of TCP waypoints made from the start state, followed with
//! CALVIN's relative actions (at most 2 cm / 0.05 rad per step), so that their actions are valid
//! `rel_actions` for play data. CALVIN's play data came from human teleoperation; these replace it.

use crate::env::{Action, Observation, TabletopEnv, TabletopError, MAX_REL_ORN, MAX_REL_POS};
use crate::euler::{quaternion_from_euler, wrap_angle};
use crate::oracle::{Part, Place, SceneInfo, Side, Task};
use crate::scene::{Block, Layout, TableLink};
use nalgebra::Vector3;
use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;

/// A TCP pose to reach, the gripper command on the way, and how long to stay once there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    /// TCP position (world).
    pub pos: Vector3<f64>,
    /// TCP yaw (CALVIN Euler z); roll stays at the gripper-down start value.
    pub yaw: f64,
    /// Pitch offset from CALVIN's initial gripper-down orientation (negative tips the fingers
    /// forward, +y, at [`FORWARD_YAW`]). 0 holds the start's roll and pitch if the gripper points
    /// down there, else turns it down (after a tilted plan in play); otherwise roll and pitch are
    /// set absolutely, so a tilt means the same from any start.
    pub tilt: f64,
    /// Gripper command (+1 open, −1 close).
    pub gripper: f64,
    /// Largest TCP move per step (m).
    pub speed: f64,
    /// Steps to stay after arriving (grasps need the fingers to close).
    pub hold: usize,
}

/// Why an expert cannot do a task from a state.
#[derive(Clone, Debug, PartialEq)]
pub enum ExpertError {
    /// The task's precondition does not hold (e.g. the LED is already on for `turn_on_led`).
    Precondition {
        /// The task.
        task: &'static str,
        /// What is missing.
        why: &'static str,
    },
    /// No expert is written for this task yet.
    Unsupported(&'static str),
}

impl fmt::Display for ExpertError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Precondition { task, why } => write!(f, "{task}: cannot start here: {why}"),
            Self::Unsupported(task) => write!(f, "{task}: no scripted expert yet"),
        }
    }
}

impl std::error::Error for ExpertError {}

/// A waypoint follower for one task.
#[derive(Clone, Debug)]
pub struct Expert {
    task: Task,
    plan: Vec<Waypoint>,
    index: usize,
    held: usize,
    /// Roll and pitch that untilted waypoints hold.
    roll_pitch: (f64, f64),
    /// Closest approach to the current waypoint so far, and steps since it last improved.
    best: f64,
    stalled: usize,
}

/// A waypoint the TCP gets no closer to (by 1 mm) for this many steps is passed over: the arm is
/// blocked or at its limits, and waiting longer would stall the plan.
const STALL_STEPS: usize = 15;

const SPEED: f64 = 0.015;
const SLOW: f64 = 0.01;
const OPEN: f64 = 1.0;
const CLOSED: f64 = -1.0;
/// Half the hand's span across the fingers (m): its collider.
const HAND_HALF_SPAN: f64 = 0.104;
/// The work surface's top (m) and its front edge (y, m), above the drawer.
const SURFACE_TOP: f64 = 0.44;
const DESK_FRONT_Y: f64 = -0.18;
/// The sliding door's handle in scene D at joint value 0 (world.rs): x range, front, top (m).
const SLIDE_HANDLE_X: [f64; 2] = [0.019, 0.061];
const SLIDE_HANDLE_FRONT: f64 = -0.033;
const SLIDE_HANDLE_TOP: f64 = 0.55;
/// Height (m) of the TCP crossing over the sliding door (its panel reaches 0.65 at the back).
const CABINET_TRANSIT_Z: f64 = 0.64;
/// Extra height when carrying a block over it (the block hangs below the pads).
const SLIDER_CARRY_DZ: f64 = 0.04;
/// The furthest back the TCP goes in the cabinet (m): link 7 and the hand clear the shelf.
const SLIDER_REACH_Y: f64 = 0.08;
/// Grasp closing time (steps).
const GRASP_HOLD: usize = 8;
/// Height of the TCP above the block centre for a grasp (m).
const GRASP_DZ: f64 = 0.002;
/// Pad reach below the TCP (m): pads end 1.5 cm under it.
const PAD_BELOW_TCP: f64 = 0.015;
/// CALVIN's initial TCP yaw: the fingers close along world x, and a negative pitch offset
/// ([`Waypoint::tilt`]) tips them forward (+y).
pub const FORWARD_YAW: f64 = 1.50014;
/// CALVIN's initial TCP roll and pitch (gripper down).
const DOWN_ROLL_PITCH: (f64, f64) = (3.09045, -0.02909);
/// The roll and pitch an expert's untilted waypoints hold from a start at (`roll`, `pitch`): the
/// start's own while the gripper points (nearly) down, else straight down, so a plan that follows
/// a tilted one in play (chained without resets) turns the gripper back down.
fn down_roll_pitch(roll: f64, pitch: f64) -> (f64, f64) {
    let (r0, p0) = DOWN_ROLL_PITCH;
    if wrap_angle(roll - r0).abs() + wrap_angle(pitch - p0).abs() < 0.15 {
        (roll, pitch)
    } else {
        DOWN_ROLL_PITCH
    }
}

/// Half length of a pad across the fingers, in the hand's x (m).
const PAD_HALF_X: f64 = 0.011;
/// Half thickness of the closed pads along the closing axis (m).
const CLOSED_PAD_HALF: f64 = 0.012;

fn wp(pos: Vector3<f64>, yaw: f64, gripper: f64, speed: f64, hold: usize) -> Waypoint {
    Waypoint { pos, yaw, tilt: 0.0, gripper, speed, hold }
}

/// Steps to wait with the gripper open after a fast move: the fingers open with only 2 N
/// (CALVIN's hundredth of the grip) and the hand's stop swings them half shut, which let them
/// land on a block's top edge and tip it over.
const REOPEN_HOLD: usize = 6;

/// Open above `at`, wait for the fingers to open, go down, close on it.
/// The hand's underside above the TCP (m), gripper down: its collider reaches 6.6 cm below
/// the hand frame, which is 14 cm above the TCP.
const HAND_UNDERSIDE: f64 = 0.074;
/// Half the hand's depth along its x axis (m).
const HAND_HALF_DEPTH: f64 = 0.032;

/// Whether the hand, gripper down at yaw `yaw` with the TCP at `at`, would overlap the sliding
/// door's handle (it stands out in front of the cabinet up to 0.55 m, where table blocks lie).
fn hits_handle(layout: &Layout, slide: f64, at: Vector3<f64>, yaw: f64) -> bool {
    if at.z + HAND_UNDERSIDE > SLIDE_HANDLE_TOP + 0.005 {
        return false;
    }
    let x0 = SLIDE_HANDLE_X[0] + layout.slide_dx() - slide - 0.005;
    let x1 = SLIDE_HANDLE_X[1] + layout.slide_dx() - slide + 0.005;
    let (y0, y1) = (SLIDE_HANDLE_FRONT - 0.005, 0.05);
    // Separating axes: world x and y, the hand's x (cos, sin) and y (sin, −cos).
    let (c, sn) = (yaw.cos().abs(), yaw.sin().abs());
    let ex = HAND_HALF_DEPTH * c + HAND_HALF_SPAN * sn;
    let ey = HAND_HALF_DEPTH * sn + HAND_HALF_SPAN * c;
    if at.x + ex < x0 || at.x - ex > x1 || at.y + ey < y0 || at.y - ey > y1 {
        return false;
    }
    let corners = [(x0, y0), (x0, y1), (x1, y0), (x1, y1)];
    for (axis, half) in [((yaw.cos(), yaw.sin()), HAND_HALF_DEPTH), ((yaw.sin(), -yaw.cos()), HAND_HALF_SPAN)]
    {
        let proj = |(x, y): (f64, f64)| (x - at.x) * axis.0 + (y - at.y) * axis.1;
        let (lo, hi) = corners
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &q| (l.min(proj(q)), h.max(proj(q))));
        if hi < -half || lo > half {
            return false;
        }
    }
    true
}

/// Whether `p` is within `r` (in x-y) of the sliding door's handle.
fn near_handle(layout: &Layout, slide: f64, p: Vector3<f64>, r: f64) -> bool {
    let x0 = SLIDE_HANDLE_X[0] + layout.slide_dx() - slide;
    let x1 = SLIDE_HANDLE_X[1] + layout.slide_dx() - slide;
    let dx = (x0 - p.x).max(p.x - x1).max(0.0);
    let dy = (SLIDE_HANDLE_FRONT - p.y).max(0.0);
    dx.hypot(dy) < r
}

/// Whether an open finger coming down at `grasp` (yaw `yaw`) onto `block` would land on another
/// block: the pads hang 4.6 cm either side of the TCP along the fingers' axis.
fn pad_lands_on_another(
    layout: &Layout,
    info: &SceneInfo,
    block: Block,
    grasp: Vector3<f64>,
    yaw: f64,
) -> bool {
    let axis = Vector3::new(yaw.sin(), -yaw.cos(), 0.0);
    Block::ALL.into_iter().filter(|&o| o != block).any(|o| {
        let s = layout.block_size(o);
        let reach = s[0].hypot(s[1]) / 2.0 + 0.015;
        let c = info.block(o).pos;
        (c.z - grasp.z).abs() < 0.05
            && [1.0, -1.0].iter().any(|side| (grasp + axis * (0.046 * side) - c).xy().norm() < reach)
    })
}

/// Into the cabinet from `from` (the TCP) toward `to` over the sliding door and the shelf's
/// edge: up to [`CABINET_TRANSIT_Z`] where it stands, across at that height, then the rest of the
/// plan goes down. A straight line would sweep the fingers through the door's panel.
fn over_the_cabinet(plan: &mut Vec<Waypoint>, from: Vector3<f64>, to: Vector3<f64>, yaw: f64, gripper: f64) {
    let z = CABINET_TRANSIT_Z.max(from.z).max(to.z);
    plan.push(wp(Vector3::new(from.x, from.y.min(0.0), z), yaw, gripper, SPEED, 0));
    plan.push(wp(Vector3::new(to.x, to.y, z), yaw, gripper, SPEED, 0));
}

fn grasp_from_above(plan: &mut Vec<Waypoint>, at: Vector3<f64>, yaw: f64) {
    plan.push(wp(at + Vector3::new(0.0, 0.0, 0.1), yaw, OPEN, SPEED, REOPEN_HOLD));
    plan.push(wp(at, yaw, OPEN, SLOW, 1));
    plan.push(wp(at, yaw, CLOSED, SLOW, GRASP_HOLD));
}

/// Grasp a handle at `from` (approached from `from + approach`), carry it to `to`, let go and
/// back off by `approach`: the drawer and the sliding door.
fn haul(plan: &mut Vec<Waypoint>, from: Vector3<f64>, to: Vector3<f64>, approach: Vector3<f64>, yaw: f64) {
    plan.push(wp(from + approach, yaw, OPEN, SPEED, 0));
    plan.push(wp(from, yaw, OPEN, SLOW, 0));
    plan.push(wp(from, yaw, CLOSED, SLOW, GRASP_HOLD));
    plan.push(wp(to, yaw, CLOSED, SLOW, 1));
    plan.push(wp(to, yaw, OPEN, SLOW, 4));
    plan.push(wp(to + approach, yaw, OPEN, SPEED, 0));
}

/// The TCP yaw, among those that close the fingers across `block`'s 4 cm side, nearest `current`.
fn grasp_yaw(block: Block, block_yaw: f64, current: f64) -> f64 {
    // With the gripper down (roll ≈ π) the fingers close along (sin yaw, −cos yaw); a block's 4 cm
    // side is its local y, (−sin b, cos b): yaw = b or b + π (any quarter turn for the cube).
    let step = if block == Block::Blue { FRAC_PI_2 } else { PI };
    let mut best = block_yaw;
    for k in -4..=4 {
        let y = wrap_angle(block_yaw + k as f64 * step);
        if wrap_angle(y - current).abs() < wrap_angle(best - current).abs() {
            best = y;
        }
    }
    best
}

/// [`grasp_yaw`] for a grasp followed by a turn of `turn`: among the grasp yaws, the nearest
/// `current` that keeps the last wrist joint (`q7` now) clear of its limits through the turn.
/// Gripper down, the TCP yaw turns against q7 one to one (roughly); a turn past the limit leaves
/// the arm stuck and the yaw target wound up, and the arm swings wildly once the plan moves on.
fn turning_grasp_yaw(block: Block, block_yaw: f64, current: f64, q7: f64, turn: f64) -> f64 {
    let step = if block == Block::Blue { FRAC_PI_2 } else { PI };
    let limit = crate::panda::JOINT_UPPER[6] - 0.2;
    let fits = |y: f64| {
        let at_grasp = q7 - wrap_angle(y - current);
        at_grasp.abs() < limit && (at_grasp - turn).abs() < limit
    };
    (-4..=4)
        .map(|k| wrap_angle(block_yaw + k as f64 * step))
        .filter(|&y| fits(y))
        .min_by(|a, b| wrap_angle(a - current).abs().total_cmp(&wrap_angle(b - current).abs()))
        .unwrap_or_else(|| grasp_yaw(block, block_yaw, current))
}

/// Half extent of a block along world x for its yaw.
fn half_x(block: Block, yaw: f64) -> f64 {
    let s = block.size();
    (yaw.cos().abs() * s[0] + yaw.sin().abs() * s[1]) / 2.0
}

/// Half extent of a block along world y for its yaw.
fn half_y(block: Block, yaw: f64) -> f64 {
    let s = block.size();
    (yaw.sin().abs() * s[0] + yaw.cos().abs() * s[1]) / 2.0
}

fn block_yaw(info: &SceneInfo, b: Block) -> f64 {
    crate::euler::euler_from_quaternion(&info.block(b).orn).z
}

fn on(info: &SceneInfo, b: Block, link: TableLink) -> bool {
    info.block(b).contacts.contains(Part::Table(link))
}

/// The block the robot holds in the air, if any (it touches the robot and nothing else).
fn held_block(info: &SceneInfo) -> Option<Block> {
    let touched = info.robot_contacts.bodies();
    Block::ALL.into_iter().find(|&b| {
        touched.contains(crate::oracle::Body::Block(b))
            && touched.len() == 1
            && info.block(b).contacts.bodies() == crate::oracle::BodySet::ROBOT
    })
}

/// Pitch offset of the switch plans (both tip the fingers forward).
const SWITCH_TILT: f64 = -0.6;

/// For the gripper tipped by `tilt` at [`FORWARD_YAW`]: the fingers' direction (from the TCP to
/// their tips) and the pads' long axis (the hand's x) signed to point up.
fn tilted_pad_axes(tilt: f64) -> (Vector3<f64>, Vector3<f64>) {
    let (roll, pitch) = DOWN_ROLL_PITCH;
    let rot = quaternion_from_euler(&Vector3::new(roll, pitch + tilt, FORWARD_YAW));
    let hx = rot * Vector3::x();
    (rot * Vector3::z(), if hx.z > 0.0 { hx } else { -hx })
}

/// Handle of the drawer at joint value `d` (its bar's centre) in the scene of `l`.
fn drawer_handle(l: &Layout, d: f64) -> Vector3<f64> {
    Vector3::new(0.18 + l.drawer_dx(), -0.2325 - d, 0.355)
}

/// Where the TCP grasps the sliding door's handle at joint value `s` in the scene of `l`: the
/// grip's part in front of the panel, the pads over its lower 5 cm.
fn slide_handle(l: &Layout, s: f64) -> Vector3<f64> {
    Vector3::new(0.04 + l.slide_dx() - s, -0.015, 0.51)
}

impl Expert {
    /// Plan `task` from the start state (`obs`, `info`).
    pub fn new(task: Task, obs: &Observation, info: &SceneInfo) -> Result<Expert, ExpertError> {
        let r = &obs.robot_obs;
        let yaw0 = r[5];
        let tcp = Vector3::new(r[0], r[1], r[2]);
        let name = task.name();
        let fail = |why| Err(ExpertError::Precondition { task: name, why });
        let above = |p: Vector3<f64>, dz: f64| Vector3::new(p.x, p.y, p.z + dz);
        // Where this scene has its mechanisms (the constants below are scene D's).
        let layout = info.scene.layout();
        let mut plan = Vec::new();
        match task {
            Task::TurnOnLed | Task::TurnOffLed => {
                if info.led == (task == Task::TurnOnLed) {
                    return fail("the LED is already in that state");
                }
                let b = Vector3::new(layout.button_x, -0.12, 0.474);
                plan.push(wp(above(b, 0.08), yaw0, CLOSED, SPEED, 0));
                plan.push(wp(b, yaw0, CLOSED, SLOW, 2));
                plan.push(wp(above(b, 0.08), yaw0, CLOSED, SLOW, 1));
            }
            Task::TurnOnLightbulb => {
                if info.lightbulb {
                    return fail("the bulb is already on");
                }
                // Gripper down, the lever's front face is at the edge of the arm's reach (IK
                // tracking ran away and left the arm wound up): as for turning it off, tip the
                // fingers forward and push the front face up along the switch's axis with the
                // pads' leading edge, to 0.075 (the bulb is on above 0.044).
                let axis = Vector3::new(0.0, 0.5, 0.866);
                let (along, up) = tilted_pad_axes(SWITCH_TILT);
                let tip = along * PAD_BELOW_TCP + up * PAD_HALF_X; // the pads' most forward edge
                let contact = Vector3::new(
                    layout.switch_x,
                    0.045 + 0.5 * info.switch - 0.003,
                    0.516 + 0.866 * info.switch,
                );
                let start = contact - tip;
                let end = start + axis * (0.075 - info.switch);
                let tilted = |w: Waypoint| Waypoint { tilt: SWITCH_TILT, ..w };
                let yaw = FORWARD_YAW;
                plan.push(tilted(wp(start + Vector3::new(0.0, -0.05, 0.03), yaw, CLOSED, SPEED, 0)));
                plan.push(tilted(wp(start + Vector3::new(0.0, -0.04, 0.0), yaw, CLOSED, SLOW, 0)));
                plan.push(tilted(wp(start, yaw, CLOSED, SLOW, 0)));
                plan.push(tilted(wp(end, yaw, CLOSED, SLOW, 1)));
                plan.push(tilted(wp(end + Vector3::new(0.0, -0.05, 0.02), yaw, CLOSED, SLOW, 0)));
            }
            Task::TurnOffLightbulb => {
                if !info.lightbulb {
                    return fail("the bulb is already off");
                }
                // Gripper down, the lever's top (z 0.61 at full travel) is out of reach: tip the
                // fingers forward and press the top face's front strip with the pads' lower edge
                // down along the axis, which keeps the pads in front of the housing's back plate
                // (y ≥ 0.10) while the lever sinks below the plate's top.
                let tilt = SWITCH_TILT;
                let axis = Vector3::new(0.0, 0.5, 0.866);
                let yaw = FORWARD_YAW;
                let (along, up) = tilted_pad_axes(tilt);
                let edge = along * PAD_BELOW_TCP - up * PAD_HALF_X;
                let contact = Vector3::new(
                    layout.switch_x,
                    0.045 + 0.5 * info.switch + 0.006,
                    0.532 + 0.866 * info.switch,
                );
                let start = contact - edge + Vector3::new(0.0, 0.0, 0.004);
                let end = start - axis * (info.switch - 0.015);
                let tilted = |w: Waypoint| Waypoint { tilt, ..w };
                plan.push(tilted(wp(start + Vector3::new(0.0, -0.03, 0.02), yaw, CLOSED, SPEED, 0)));
                plan.push(tilted(wp(start, yaw, CLOSED, SLOW, 0)));
                plan.push(tilted(wp(end, yaw, CLOSED, SLOW, 1)));
                plan.push(tilted(wp(end + Vector3::new(0.0, -0.05, 0.05), yaw, CLOSED, SLOW, 0)));
            }
            Task::OpenDrawer | Task::CloseDrawer => {
                let open = task == Task::OpenDrawer;
                if open && info.drawer > 0.09 {
                    return fail("the drawer is too far open to open it by 12 cm");
                }
                if !open && info.drawer < 0.13 {
                    return fail("the drawer is not open far enough to close it by 12 cm");
                }
                let h = drawer_handle(layout, info.drawer);
                let to = drawer_handle(layout, if open { 0.215 } else { 0.0 });
                haul(&mut plan, h, to, Vector3::new(0.0, 0.0, 0.1), yaw0);
            }
            Task::MoveSlider(side) => {
                let left = side == Side::Left;
                if left && info.slide > layout.slide_range - 0.16 {
                    return fail("the door is too far left to move it 15 cm left");
                }
                if !left && info.slide < 0.16 {
                    return fail("the door is too far right to move it 15 cm right");
                }
                let h = slide_handle(layout, info.slide);
                let to = slide_handle(layout, if left { layout.slide_range - 0.005 } else { 0.0 });
                haul(&mut plan, h, to, Vector3::new(0.0, -0.07, 0.0), yaw0);
            }
            Task::Lift(b, place) => {
                let link = match place {
                    Place::Table => TableLink::Base,
                    Place::Slider => TableLink::Plank,
                    Place::Drawer => TableLink::Drawer,
                };
                if !on(info, b, link) || (place == Place::Table && info.block(b).pos.y > 0.0) {
                    return fail("the block is not on that surface");
                }
                if !info.block(b).contacts.bodies().blocks().is_empty() {
                    return fail("the block touches another block");
                }
                let p = info.block(b).pos;
                let yaw = grasp_yaw(b, block_yaw(info, b), yaw0);
                let mut grasp = Vector3::new(p.x, p.y, p.z + GRASP_DZ);
                if place == Place::Drawer {
                    // Down in the drawer the hand is below the work surface (top 0.44), whose
                    // front edge is at y −0.18: the hand's span must stay in front of it, the
                    // TCP sliding up to 1.3 cm along the fingers' axis to make room.
                    let (c, sn) = (yaw.cos(), yaw.sin());
                    let reach = HAND_HALF_SPAN * c.abs() + HAND_HALF_DEPTH * sn.abs();
                    // (1.2 cm margin: CALVIN's gripper rolls 0.05 rad off vertical, which moves
                    // the hand's top 8 mm toward the desk.)
                    let over = grasp.y + reach - (DESK_FRONT_Y - 0.012);
                    if grasp.z + HAND_UNDERSIDE < SURFACE_TOP && over > 0.0 {
                        let along = over / c.abs().max(1e-6);
                        if along > 0.013 {
                            return fail("the desk's front edge is in the hand's way");
                        }
                        // The fingers' axis is (sin yaw, −cos yaw): move along it toward −y.
                        let dir = if c > 0.0 { 1.0 } else { -1.0 };
                        grasp += Vector3::new(sn, -c, 0.0) * (dir * along);
                    }
                }
                if place == Place::Slider {
                    // The cabinet is open above (CALVIN's desk): down onto the block unless the
                    // sliding door is over the hand's footprint (20 cm across the fingers).
                    // The shelf overhangs the cabinet's back from y 0.128 at 0.628-0.648 m, below
                    // the hand's top: the hand must stay in front of it, so it comes down with the
                    // fingers closing along x (its thin side toward the shelf) and no further back
                    // than y 0.08 (link 7 reaches 4.4 cm behind the TCP). Blocks yawed up to 0.5
                    // rad off square up between the closing pads.
                    let yaw_x = wrap_angle(FRAC_PI_2 + PI * ((yaw0 - FRAC_PI_2) / PI).round());
                    let off = wrap_angle(yaw - yaw_x).abs();
                    if off > 0.5 {
                        return fail(
                            "the block's long side faces the front; the fingers cannot close across it there",
                        );
                    }
                    let door = -0.10 + layout.slide_dx() - info.slide;
                    let reach = HAND_HALF_SPAN + 0.01;
                    if p.x + reach > door && p.x - reach < door + 0.28 {
                        return fail("the sliding door is over the block or the hand's way to it");
                    }
                    // The cabinet's sides (the sloped blocks beside it) bound the hand's span; a
                    // block near one is grasped up to 1.3 cm off-centre (the first pad to touch
                    // slides it over).
                    let (side_lo, side_hi) = (-0.36 + layout.cabinet_dx, 0.16 + layout.cabinet_dx);
                    // (The hand reaches 10.4 cm to its -y side, 10 cm to its +y side; the gripper's
                    // 0.05 rad roll leans its top 4 mm further to the -y side.)
                    let (to_lo, to_hi) = if yaw_x > 0.0 {
                        (HAND_HALF_SPAN + 0.006, 0.102)
                    } else {
                        (0.102, HAND_HALF_SPAN + 0.006)
                    };
                    let x = p.x.clamp(side_lo + to_lo, side_hi - to_hi);
                    if (x - p.x).abs() > 0.013 {
                        return fail("the block is too close to the cabinet's side for the hand");
                    }
                    let grasp = Vector3::new(x, grasp.y.min(SLIDER_REACH_Y), grasp.z);
                    let yaw = yaw_x;
                    over_the_cabinet(&mut plan, tcp, grasp, yaw, OPEN);
                    grasp_from_above(&mut plan, grasp, yaw);
                    // Out forward first, then up: the shelf overhangs the cabinet's back.
                    let forward = Vector3::new(grasp.x, grasp.y - 0.03, grasp.z + 0.01);
                    plan.push(wp(forward, yaw, CLOSED, SLOW, 0));
                    plan.push(wp(above(forward, 0.08), yaw, CLOSED, SLOW, 2));
                } else {
                    if hits_handle(layout, info.slide, grasp, yaw) {
                        return fail("the sliding door's handle is in the hand's way");
                    }
                    if pad_lands_on_another(layout, info, b, grasp, yaw) {
                        return fail("a finger would come down on another block");
                    }
                    grasp_from_above(&mut plan, grasp, yaw);
                    plan.push(wp(above(grasp, 0.12), yaw, CLOSED, SLOW, 2));
                }
            }
            Task::Push(b, side) => {
                if !on(info, b, TableLink::Base) || info.block(b).pos.y > 0.0 {
                    return fail("the block is not on the table");
                }
                let p = info.block(b).pos;
                let dir = if side == Side::Right { 1.0 } else { -1.0 };
                let by = block_yaw(info, b);
                let (hx, hy) = (half_x(b, by), half_y(b, by));
                let size = layout.block_size(b);
                // A block pushed off-centre turns; near the front edge a corner would go over.
                if p.y - (size[0].hypot(size[1]) / 2.0) < -0.172 {
                    return fail("the block is too close to the table's front edge to push it");
                }
                // The closed pads' flat side squares the block up against them as it goes: its
                // half extent along x becomes that of the face they push, so it can go further
                // before it meets the button's plate than its start yaw suggests (CALVIN's spot
                // at x 0.05 leaves 0.107 to the plate: yawed blocks get there flush).
                let hx_flush = if by.sin().abs() > by.cos().abs() { size[1] / 2.0 } else { size[0] / 2.0 };
                // The block travels up to 0.138 (the stroke less the gap), less where the
                // button's plate or the end of the free table is in its way; the oracle needs 0.1
                // and ends the task as soon as it is past that.
                let mut travel: f64 = 0.138;
                let plate = crate::world::BUTTON_PLATE.shifted(layout.button_dx());
                if p.y - hy < plate.max[1] + 0.005 && p.y + hy > plate.min[1] - 0.005 {
                    let room = if dir < 0.0 && p.x > plate.max[0] {
                        p.x - hx_flush - plate.max[0] - 0.003
                    } else if dir > 0.0 && p.x < plate.min[0] {
                        plate.min[0] - p.x - hx_flush - 0.003
                    } else {
                        f64::INFINITY
                    };
                    travel = travel.min(room);
                }
                if travel < 0.104 {
                    return fail("the button's plate is in the block's way");
                }
                // The table ends at x ±0.44; on the left the arm's base is near.
                travel = travel.min(if dir > 0.0 { 0.42 - hx - p.x } else { p.x + 0.30 });
                if travel < 0.104 {
                    return fail("the push would leave the free table area");
                }
                let gap = 0.012;
                let start = Vector3::new(p.x - dir * (hx + CLOSED_PAD_HALF + gap), p.y, p.z);
                let end = Vector3::new(p.x + dir * (travel - hx_flush - CLOSED_PAD_HALF), p.y, p.z);
                // Far right the gripper cannot point straight down at the table's height (the
                // arm is stretched and IK tracking fails): tip the fingers forward there.
                let tilt = if start.x.max(end.x) > 0.26 { -0.6 } else { 0.0 };
                let yaw = if tilt != 0.0 { FORWARD_YAW } else { yaw0 };
                let tilted = |w: Waypoint| Waypoint { tilt, ..w };
                if tilt == 0.0
                    && (0..=20).any(|k| {
                        hits_handle(layout, info.slide, start + (end - start) * (k as f64 / 20.0), yaw)
                    })
                {
                    return fail("the sliding door's handle is in the hand's way");
                }
                plan.push(tilted(wp(above(start, 0.08), yaw, CLOSED, SPEED, 0)));
                plan.push(tilted(wp(start, yaw, CLOSED, SLOW, 0)));
                plan.push(tilted(wp(end, yaw, CLOSED, SLOW, 0)));
                plan.push(tilted(wp(above(end, 0.08), yaw, CLOSED, SLOW, 0)));
            }
            Task::Rotate(b, side) => {
                if !on(info, b, TableLink::Base) || info.block(b).pos.y > 0.0 {
                    return fail("the block is not on the table");
                }
                let p = info.block(b).pos;
                let turn = if side == Side::Left { 1.65 } else { -1.65 };
                let yaw = turning_grasp_yaw(b, block_yaw(info, b), yaw0, r[13], turn);
                let grasp = Vector3::new(p.x, p.y, p.z + GRASP_DZ);
                // Down at the grasp yaw; the turn is 3 cm up, above the handle, and a hand that
                // sets the block down on the handle's top lets go of it a centimetre high.
                if hits_handle(layout, info.slide, grasp, yaw) {
                    return fail("the sliding door's handle is in the hand's way");
                }
                if pad_lands_on_another(layout, info, b, grasp, yaw) {
                    return fail("a finger would come down on another block");
                }
                grasp_from_above(&mut plan, grasp, yaw);
                plan.push(wp(above(grasp, 0.03), yaw, CLOSED, SLOW, 0));
                plan.push(wp(above(grasp, 0.03), wrap_angle(yaw + turn), CLOSED, SLOW, 0));
                plan.push(wp(above(grasp, 0.004), wrap_angle(yaw + turn), CLOSED, SLOW, 2));
                plan.push(wp(above(grasp, 0.004), wrap_angle(yaw + turn), OPEN, SLOW, 5));
                plan.push(wp(above(grasp, 0.1), wrap_angle(yaw + turn), OPEN, SPEED, 0));
            }
            Task::PlaceInDrawer | Task::PlaceInSlider | Task::StackBlock => {
                let Some(held) = held_block(info) else {
                    return fail("the robot holds no block in the air");
                };
                let hp = info.block(held).pos;
                // Where the block's centre should end up, and how to get there.
                let (dest, via_front) = match task {
                    Task::PlaceInDrawer => {
                        if info.drawer < 0.15 {
                            return fail("the drawer is not open");
                        }
                        (Vector3::new(0.18 + layout.drawer_dx(), -0.27 - (info.drawer - 0.22), 0.342), false)
                    }
                    Task::PlaceInSlider => {
                        // Where the hand fits in the cabinet (its sides, the door), the TCP in
                        // front of the shelf (as for lifts from there), the spot farthest from
                        // the blocks already inside.
                        let (side_lo, side_hi) = (-0.36 + layout.cabinet_dx, 0.16 + layout.cabinet_dx);
                        let door = -0.10 + layout.slide_dx() - info.slide;
                        let reach = HAND_HALF_SPAN + 0.01;
                        let inside: Vec<f64> = Block::ALL
                            .into_iter()
                            .filter(|&o| o != held && info.block(o).pos.y > 0.02)
                            .map(|o| info.block(o).pos.x)
                            .collect();
                        let clearance =
                            |x: f64| inside.iter().map(|&o| (o - x).abs()).fold(f64::INFINITY, f64::min);
                        let best = (0..=60)
                            .map(|k| side_lo + HAND_HALF_SPAN + 0.004 + k as f64 * 0.005)
                            .filter(|&x| {
                                x <= side_hi - 0.104 && (x + reach < door || x - reach > door + 0.28)
                            })
                            .max_by(|&a, &b| clearance(a).total_cmp(&clearance(b)));
                        let Some(x) = best.filter(|&x| clearance(x) > 0.075) else {
                            return fail("no room in the cabinet beside the door and the blocks there");
                        };
                        (Vector3::new(x, SLIDER_REACH_Y - 0.005, 0.463), true)
                    }
                    _ => {
                        let Some(base) = Block::ALL
                            .into_iter()
                            .filter(|&o| {
                                o != held && on(info, o, TableLink::Base) && info.block(o).pos.y < 0.0
                            })
                            .min_by(|&a, &b| {
                                let d = |o: Block| (info.block(o).pos - hp).xy().norm();
                                d(a).total_cmp(&d(b))
                            })
                        else {
                            return fail("no block on the table to stack onto");
                        };
                        (info.block(base).pos + Vector3::new(0.0, 0.0, 0.042), false)
                    }
                };
                let tcp_dz = r[2] - hp.z; // keep the grasp offset
                let at = |p: Vector3<f64>| Vector3::new(p.x, p.y, p.z + tcp_dz);
                let yaw = r[5];
                if via_front {
                    // Over the door and down into the open half, fingers closing along x.
                    let yaw = wrap_angle(FRAC_PI_2 + PI * ((yaw - FRAC_PI_2) / PI).round());
                    let carry = Vector3::new(0.0, 0.0, SLIDER_CARRY_DZ);
                    over_the_cabinet(&mut plan, tcp + carry, at(dest) + carry, yaw, CLOSED);
                    plan.push(wp(at(above(dest, 0.02)), yaw, CLOSED, SLOW, 0));
                    plan.push(wp(at(dest), yaw, CLOSED, SLOW, 1));
                    plan.push(wp(at(dest), yaw, OPEN, SLOW, 5));
                    plan.push(wp(at(above(dest, 0.1)), yaw, OPEN, SLOW, 0));
                } else {
                    // Far right, as for pushes, the arm cannot hold the gripper down above the
                    // base: carry lower and tip the fingers forward (the block turns with them
                    // about the grasp axis and settles flat when let go).
                    let far = dest.x > 0.27;
                    let tilt = if far { -0.35 } else { 0.0 };
                    let (lift, hover) = if far { (0.02, 0.03) } else { (0.05, 0.06) };
                    let yaw = if far { FORWARD_YAW } else { yaw };
                    let tilted = |w: Waypoint| Waypoint { tilt, ..w };
                    // The held block hangs at the handle's height over the base block: keep
                    // its footprint (and the hand's) clear of the handle.
                    let hs = layout.block_size(held);
                    if !far
                        && (hits_handle(layout, info.slide, at(dest), yaw)
                            || near_handle(layout, info.slide, dest, hs[0].hypot(hs[1]) / 2.0 + 0.01))
                    {
                        return fail("the sliding door's handle is in the way");
                    }
                    plan.push(wp(at(above(hp, lift)), yaw, CLOSED, SLOW, 0));
                    plan.push(tilted(wp(at(above(dest, hover)), yaw, CLOSED, SLOW, 0)));
                    plan.push(tilted(wp(at(dest), yaw, CLOSED, SLOW, 1)));
                    plan.push(tilted(wp(at(dest), yaw, OPEN, SLOW, 5)));
                    plan.push(tilted(wp(at(above(dest, 0.08)), yaw, OPEN, SPEED, 0)));
                }
            }
            Task::UnstackBlock => {
                let Some(top) = Block::ALL.into_iter().find(|&b| {
                    let c = info.block(b).contacts.bodies();
                    !c.blocks().is_empty() && c.is_subset(c.blocks())
                }) else {
                    return fail("no block rests on another one");
                };
                let p = info.block(top).pos;
                let yaw = grasp_yaw(top, block_yaw(info, top), yaw0);
                let grasp = Vector3::new(p.x, p.y, p.z + GRASP_DZ);
                grasp_from_above(&mut plan, grasp, yaw);
                plan.push(wp(above(grasp, 0.08), yaw, CLOSED, SLOW, 2));
            }
            Task::PushIntoDrawer => {
                if info.drawer < 0.18 {
                    return fail("the drawer is not open");
                }
                let Some(b) = Block::ALL.into_iter().find(|&b| {
                    let o = info.block(b);
                    o.contacts == crate::oracle::ContactSet::of(&[Part::Table(TableLink::Base)])
                        && (0.02..=0.34).contains(&o.pos.x)
                        && o.pos.y < 0.0
                }) else {
                    return fail("no lone block on the table in front of the drawer");
                };
                let p = info.block(b).pos;
                let s = b.size();
                let by = block_yaw(info, b);
                let hy = (by.sin().abs() * s[0] + by.cos().abs() * s[1]) / 2.0;
                // Behind the block (+y), pads at its height; sweep it over the front edge.
                let start = Vector3::new(p.x, p.y + hy + CLOSED_PAD_HALF + 0.012, p.z);
                // Fingers closing along x: the hand's thin side (3.2 cm) toward the cabinet
                // behind the block, whose sloped sides and door handle a 20 cm span would hit.
                let yaw = yaw0;
                let end = Vector3::new(p.x, -0.20 + hy, p.z);
                if (0..=10)
                    .any(|k| hits_handle(layout, info.slide, start + (end - start) * (k as f64 / 10.0), yaw))
                {
                    return fail("the sliding door's handle is in the hand's way");
                }
                plan.push(wp(above(start, 0.08), yaw, CLOSED, SPEED, 0));
                plan.push(wp(start, yaw, CLOSED, SLOW, 0));
                plan.push(wp(Vector3::new(p.x, -0.20 + hy, p.z), yaw, CLOSED, SLOW, 0));
                plan.push(wp(Vector3::new(p.x, -0.20 + hy, p.z + 0.08), yaw, CLOSED, SLOW, 20));
            }
        }
        Ok(Expert {
            task,
            plan,
            index: 0,
            held: 0,
            roll_pitch: down_roll_pitch(r[3], r[4]),
            best: f64::INFINITY,
            stalled: 0,
        })
    }

    /// The task this expert does.
    pub fn task(&self) -> Task {
        self.task
    }

    /// The next relative action, or `None` once the plan is done.
    pub fn act(&mut self, obs: &Observation) -> Option<Action> {
        let w = *self.plan.get(self.index)?;
        let r = &obs.robot_obs;
        let d = w.pos - Vector3::new(r[0], r[1], r[2]);
        let dyaw = wrap_angle(w.yaw - r[5]);
        let (roll, pitch) =
            if w.tilt == 0.0 { self.roll_pitch } else { (DOWN_ROLL_PITCH.0, DOWN_ROLL_PITCH.1 + w.tilt) };
        let droll = wrap_angle(roll - r[3]);
        let dpitch = wrap_angle(pitch - r[4]);
        // Untilted waypoints steer the roll and pitch without waiting for them (as before tilts
        // existed); tilted ones wait for the tilt.
        let pitch_err = if w.tilt == 0.0 { 0.0 } else { droll.abs() + dpitch.abs() };
        let err = d.norm() + 0.05 * (dyaw.abs() + pitch_err);
        if err < self.best - 1e-3 {
            (self.best, self.stalled) = (err, 0);
        } else {
            self.stalled += 1;
        }
        let arrived = d.norm() < 2e-3 && dyaw.abs() < 0.02 && pitch_err < 0.02;
        if arrived {
            self.held += 1;
        }
        if (arrived && self.held > w.hold) || self.stalled > STALL_STEPS + w.hold {
            self.index += 1;
            (self.held, self.best, self.stalled) = (0, f64::INFINITY, 0);
            return self.act(obs);
        }
        let step = if d.norm() > w.speed { d * (w.speed / d.norm()) } else { d };
        let clip = |v: f64, m: f64| (v / m).clamp(-1.0, 1.0);
        Some(Action::Relative([
            clip(step.x, MAX_REL_POS),
            clip(step.y, MAX_REL_POS),
            clip(step.z, MAX_REL_POS),
            clip(droll, MAX_REL_ORN),
            clip(dpitch, MAX_REL_ORN),
            clip(dyaw, MAX_REL_ORN),
            w.gripper,
        ]))
    }
}

/// A start state for `task` from sampling seed `seed`: CALVIN's sampled scene, changed where the
/// task needs it (the LED or bulb on to turn it off, the drawer or door open to close it, a block
/// in the open drawer to lift it from there). Whether the expert can start is still its check.
pub fn prepare_start(env: &mut TabletopEnv, task: Task, seed: u64) -> Result<Observation, TabletopError> {
    let obs = env.reset(seed)?;
    let (robot, mut scene) = (obs.robot_obs, obs.scene_obs);
    let layout = env.scene().layout();
    match task {
        Task::TurnOffLed => scene[5] = 1.0,
        Task::TurnOffLightbulb => {
            scene[3] = 0.088;
            scene[4] = 1.0;
        }
        Task::CloseDrawer => scene[1] = 0.2,
        Task::MoveSlider(Side::Right) => scene[0] = 0.28,
        Task::PlaceInDrawer | Task::PlaceInSlider | Task::StackBlock => {
            if task == Task::PlaceInDrawer {
                scene[1] = 0.22;
            }
            env.reset_to_state(&robot, &scene)?;
            // Hold some block first: the first one the lift expert can take off the table.
            for b in Block::ALL {
                let lift = Task::Lift(b, Place::Table);
                if let Ok(Some(_)) = run_expert(env, lift, 120) {
                    return Ok(env.observation());
                }
                env.reset_to_state(&robot, &scene)?;
            }
            return Ok(env.observation());
        }
        Task::UnstackBlock => {
            // Put one block on another where both fit on the table.
            let (top, bottom) = (6 + 6 * Block::Blue.index(), 6 + 6 * Block::Red.index());
            let x = 0.05 + 0.25 * ((seed % 5) as f64 / 4.0);
            let (yaw_bottom, yaw_top) = (scene[bottom + 5], scene[top + 5]);
            scene[bottom..bottom + 6].copy_from_slice(&[x, -0.11, 0.46, 0.0, 0.0, yaw_bottom]);
            scene[top..top + 6].copy_from_slice(&[x, -0.11, 0.5005, 0.0, 0.0, yaw_top]);
            let pink = 6 + 6 * Block::Pink.index();
            if scene[pink + 1] < 0.0 {
                scene[pink..pink + 3].copy_from_slice(&[-0.24 + layout.cabinet_dx, 0.085, 0.4605]);
            }
        }
        Task::PushIntoDrawer => scene[1] = 0.22,
        Task::Lift(b, Place::Drawer) => {
            scene[1] = 0.22;
            let k = 6 + 6 * b.index();
            // A spot in the open drawer's cavity, varied by the seed.
            let x = 0.04 + layout.drawer_dx() + 0.28 * ((seed % 7) as f64 / 6.0);
            let yaw = scene[k + 5];
            scene[k..k + 6].copy_from_slice(&[x, -0.29, 0.3402, 0.0, 0.0, yaw]);
            // Keep the other blocks out of the way of the drawer.
            for other in Block::ALL.iter().filter(|&&o| o != b) {
                let j = 6 + 6 * other.index();
                if scene[j + 1] < 0.0 && scene[j + 2] < 0.5 {
                    scene[j + 1] = scene[j + 1].max(-0.05);
                }
            }
        }
        _ => return Ok(obs),
    }
    env.reset_to_state(&robot, &scene)?;
    // Let what was moved settle (ten still steps, gripper open).
    let mut obs = env.observation();
    for _ in 0..10 {
        obs = env.step(&Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]))?;
    }
    Ok(obs)
}

/// Run the expert for `task` from the env's current state for at most `max_steps` steps,
/// checking the oracle after every step (CALVIN's evaluation). `Ok(Some(k))`: solved at step k.
pub fn run_expert(env: &mut TabletopEnv, task: Task, max_steps: usize) -> Result<Option<usize>, ExpertError> {
    let start_obs = env.observation();
    let start = env.scene_info();
    let mut expert = Expert::new(task, &start_obs, &start)?;
    let mut obs = start_obs;
    for k in 1..=max_steps {
        let Some(action) = expert.act(&obs) else { break };
        obs = env.step(&action).expect("expert actions are finite");
        if task.check(&start, &env.scene_info()) {
            return Ok(Some(k));
        }
    }
    Ok(None)
}
