//! CALVIN's task oracle (spec §4.1): which of the 34 tasks a change from a start snapshot to an
//! end snapshot accomplishes, with CALVIN's exact conditions and thresholds.
//!
//! Snapshots are plain `Copy` values; contact sets are bitsets over the fixed universe of parts
//! (ground, robot links, desk links, blocks), so checking every task each step allocates nothing.

use crate::euler::euler_from_quaternion;
use crate::scene::{Block, Scene, TableLink, ROBOT_LINKS};
use nalgebra::{UnitQuaternion, Vector3};

/// A body, as CALVIN's oracle compares body uids.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Body {
    /// The ground plane.
    Ground,
    /// The whole robot (any link).
    Robot,
    /// The desk with its mechanisms.
    Table,
    /// One of the blocks.
    Block(Block),
}

impl Body {
    fn bit(self) -> u8 {
        match self {
            Body::Ground => 1,
            Body::Robot => 2,
            Body::Table => 4,
            Body::Block(b) => 8 << b.index(),
        }
    }
}

/// A set of bodies (CALVIN's `uids`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct BodySet(u8);

const BLOCK_BODIES: BodySet = BodySet(8 | 16 | 32);

impl BodySet {
    /// The robot alone.
    pub const ROBOT: BodySet = BodySet(2);

    /// Whether `body` is in the set.
    pub fn contains(self, body: Body) -> bool {
        self.0 & body.bit() != 0
    }
    /// The number of bodies.
    pub fn len(self) -> u32 {
        self.0.count_ones()
    }
    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// Only the blocks of the set.
    pub fn blocks(self) -> BodySet {
        BodySet(self.0 & BLOCK_BODIES.0)
    }
    /// The set without `body`.
    pub fn without(self, body: Body) -> BodySet {
        BodySet(self.0 & !body.bit())
    }
    /// Whether every member is also in `other`.
    pub fn is_subset(self, other: BodySet) -> bool {
        self.0 & !other.0 == 0
    }
}

/// One contact partner: a body and, for the robot and the desk, which link (CALVIN's
/// `(bodyUid, linkIndex)` pairs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// The ground plane.
    Ground,
    /// Robot link by CALVIN's PyBullet index (0..16).
    Robot(u8),
    /// A desk link.
    Table(TableLink),
    /// A block (single-link bodies).
    Block(Block),
}

impl Part {
    fn bit(self) -> u32 {
        // Bit layout: 0 ground, 1..=16 robot links, 17..=24 desk links, 25..=27 blocks.
        match self {
            Part::Ground => 0,
            Part::Robot(link) => 1 + u32::from(link.min(ROBOT_LINKS - 1)),
            Part::Table(link) => 1 + u32::from(ROBOT_LINKS) + link as u32,
            Part::Block(b) => 1 + u32::from(ROBOT_LINKS) + TableLink::ALL.len() as u32 + b.index() as u32,
        }
    }

    /// The body the part belongs to.
    pub fn body(self) -> Body {
        match self {
            Part::Ground => Body::Ground,
            Part::Robot(_) => Body::Robot,
            Part::Table(_) => Body::Table,
            Part::Block(b) => Body::Block(b),
        }
    }
}

const ROBOT_PARTS: u32 = ((1 << ROBOT_LINKS) - 1) << 1;

/// The parts some object touches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct ContactSet(u32);

impl ContactSet {
    /// The empty set.
    pub const EMPTY: ContactSet = ContactSet(0);

    /// A set of the given parts.
    pub fn of(parts: &[Part]) -> ContactSet {
        let mut s = ContactSet::EMPTY;
        for &p in parts {
            s.insert(p);
        }
        s
    }
    /// Add a part.
    pub fn insert(&mut self, part: Part) {
        self.0 |= 1 << part.bit();
    }
    /// Whether `part` is in the set.
    pub fn contains(self, part: Part) -> bool {
        self.0 & (1 << part.bit()) != 0
    }
    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The number of parts.
    pub fn len(self) -> u32 {
        self.0.count_ones()
    }
    /// The set without the robot's links.
    pub fn without_robot(self) -> ContactSet {
        ContactSet(self.0 & !ROBOT_PARTS)
    }
    /// Whether every member is also in `other`.
    pub fn is_subset(self, other: ContactSet) -> bool {
        self.0 & !other.0 == 0
    }
    /// The parts in the set (robot links first, then desk links, then blocks; the ground first).
    pub fn parts(self) -> impl Iterator<Item = Part> {
        let robot = (0..ROBOT_LINKS).map(Part::Robot);
        let all = std::iter::once(Part::Ground)
            .chain(robot)
            .chain(TableLink::ALL.map(Part::Table))
            .chain(Block::ALL.map(Part::Block));
        all.filter(move |&p| self.contains(p))
    }
    /// The bodies of the parts (CALVIN's `uids`).
    pub fn bodies(self) -> BodySet {
        let mut b = 0u8;
        if self.contains(Part::Ground) {
            b |= Body::Ground.bit();
        }
        if self.0 & ROBOT_PARTS != 0 {
            b |= Body::Robot.bit();
        }
        if TableLink::ALL.iter().any(|&l| self.contains(Part::Table(l))) {
            b |= Body::Table.bit();
        }
        for blk in Block::ALL {
            if self.contains(Part::Block(blk)) {
                b |= Body::Block(blk).bit();
            }
        }
        BodySet(b)
    }
}

/// What the oracle knows of a movable object.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ObjectInfo {
    /// Position of the block's centre (m, world).
    pub pos: Vector3<f64>,
    /// Orientation (world).
    pub orn: UnitQuaternion<f64>,
    /// Linear velocity (m/s).
    pub lin_vel: Vector3<f64>,
    /// Angular velocity (rad/s).
    pub ang_vel: Vector3<f64>,
    /// Parts it touches at the last physics substep.
    pub contacts: ContactSet,
}

impl ObjectInfo {
    /// A block at rest at `pos` with yaw `yaw`, touching `contacts`.
    pub fn resting(pos: [f64; 3], yaw: f64, contacts: ContactSet) -> Self {
        Self {
            pos: Vector3::from(pos),
            orn: UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
            lin_vel: Vector3::zeros(),
            ang_vel: Vector3::zeros(),
            contacts,
        }
    }

    fn still(&self) -> bool {
        self.lin_vel.amax() < 1.0 && self.ang_vel.amax() < 1.0
    }
}

/// The oracle's snapshot of the scene (CALVIN's `scene_info` plus the robot's contacts).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneInfo {
    /// The blocks in [`Block::ALL`] order.
    pub blocks: [ObjectInfo; 3],
    /// Sliding door joint (m).
    pub slide: f64,
    /// Drawer joint (m).
    pub drawer: f64,
    /// Button joint (m).
    pub button: f64,
    /// Switch joint (m).
    pub switch: f64,
    /// Light bulb's logical state.
    pub lightbulb: bool,
    /// LED's logical state.
    pub led: bool,
    /// Parts the robot touches.
    pub robot_contacts: ContactSet,
    /// The scene (where its mechanisms are; the oracle itself does not look).
    pub scene: Scene,
}

impl SceneInfo {
    /// The snapshot of `block`.
    pub fn block(&self, block: Block) -> &ObjectInfo {
        &self.blocks[block.index()]
    }
}

/// Left or right, as the robot sees the desk (left: toward −x; for the slider, the joint grows).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// Toward −x.
    Left,
    /// Toward +x.
    Right,
}

/// Where a lifted block started.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Place {
    /// The work surface.
    Table,
    /// The cabinet floor under the sliding door.
    Slider,
    /// The drawer.
    Drawer,
}

/// One of CALVIN's 34 tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Task {
    /// Turn a block about the vertical by more than 60° (left: counter-clockwise from above).
    Rotate(Block, Side),
    /// Push a block more than 10 cm along x while it keeps its supports.
    Push(Block, Side),
    /// Move the sliding door more than 15 cm.
    MoveSlider(Side),
    /// Pull the drawer out more than 12 cm.
    OpenDrawer,
    /// Push the drawer in more than 12 cm.
    CloseDrawer,
    /// Lift a block off a surface so that only the robot holds it.
    Lift(Block, Place),
    /// Put a held block down in the slider compartment.
    PlaceInSlider,
    /// Put a held block down in the drawer.
    PlaceInDrawer,
    /// Put a block onto another one.
    StackBlock,
    /// Take a stacked block off.
    UnstackBlock,
    /// Turn the bulb on (switch up).
    TurnOnLightbulb,
    /// Turn the bulb off (switch down).
    TurnOffLightbulb,
    /// Turn the LED on (press the button).
    TurnOnLed,
    /// Turn the LED off (press the button).
    TurnOffLed,
    /// Push a block from the table into the open drawer without holding it.
    PushIntoDrawer,
}

const fn all_tasks() -> [Task; 34] {
    use Block::{Blue, Pink, Red};
    use Side::{Left, Right};
    [
        Task::Rotate(Red, Right),
        Task::Rotate(Red, Left),
        Task::Rotate(Blue, Right),
        Task::Rotate(Blue, Left),
        Task::Rotate(Pink, Right),
        Task::Rotate(Pink, Left),
        Task::Push(Red, Right),
        Task::Push(Red, Left),
        Task::Push(Blue, Right),
        Task::Push(Blue, Left),
        Task::Push(Pink, Right),
        Task::Push(Pink, Left),
        Task::MoveSlider(Left),
        Task::MoveSlider(Right),
        Task::OpenDrawer,
        Task::CloseDrawer,
        // CALVIN's task table lists the lifts by colour, then place: its task ids follow it.
        Task::Lift(Red, Place::Table),
        Task::Lift(Red, Place::Slider),
        Task::Lift(Red, Place::Drawer),
        Task::Lift(Blue, Place::Table),
        Task::Lift(Blue, Place::Slider),
        Task::Lift(Blue, Place::Drawer),
        Task::Lift(Pink, Place::Table),
        Task::Lift(Pink, Place::Slider),
        Task::Lift(Pink, Place::Drawer),
        Task::PlaceInSlider,
        Task::PlaceInDrawer,
        Task::StackBlock,
        Task::UnstackBlock,
        Task::TurnOnLightbulb,
        Task::TurnOffLightbulb,
        Task::TurnOnLed,
        Task::TurnOffLed,
        Task::PushIntoDrawer,
    ]
}

/// CALVIN's task names, in [`Task::ALL`] order: the order of CALVIN's task table
/// (`new_playtable_tasks.yaml`), so that a task's index is CALVIN's `task_to_id`.
pub const TASK_NAMES: [&str; 34] = [
    "rotate_red_block_right",
    "rotate_red_block_left",
    "rotate_blue_block_right",
    "rotate_blue_block_left",
    "rotate_pink_block_right",
    "rotate_pink_block_left",
    "push_red_block_right",
    "push_red_block_left",
    "push_blue_block_right",
    "push_blue_block_left",
    "push_pink_block_right",
    "push_pink_block_left",
    "move_slider_left",
    "move_slider_right",
    "open_drawer",
    "close_drawer",
    "lift_red_block_table",
    "lift_red_block_slider",
    "lift_red_block_drawer",
    "lift_blue_block_table",
    "lift_blue_block_slider",
    "lift_blue_block_drawer",
    "lift_pink_block_table",
    "lift_pink_block_slider",
    "lift_pink_block_drawer",
    "place_in_slider",
    "place_in_drawer",
    "stack_block",
    "unstack_block",
    "turn_on_lightbulb",
    "turn_off_lightbulb",
    "turn_on_led",
    "turn_off_led",
    "push_into_drawer",
];

impl Task {
    /// Every task, in a fixed order (the index of [`TaskSet`]).
    pub const ALL: [Task; 34] = all_tasks();

    /// Position in [`Task::ALL`].
    pub fn index(self) -> usize {
        Task::ALL.iter().position(|&t| t == self).expect("every task is in Task::ALL")
    }

    /// CALVIN's name of the task, e.g. `lift_red_block_slider`.
    pub fn name(self) -> &'static str {
        TASK_NAMES[self.index()]
    }

    /// The task called `name` (CALVIN's spelling).
    pub fn from_name(name: &str) -> Option<Task> {
        TASK_NAMES.iter().position(|&n| n == name).map(|i| Task::ALL[i])
    }

    /// Whether going from `start` to `end` accomplishes the task, by CALVIN's effective rules.
    pub fn check(self, start: &SceneInfo, end: &SceneInfo) -> bool {
        self.check_with(start, end, &Rules::CALVIN)
    }

    /// Whether going from `start` to `end` accomplishes the task under `rules`.
    pub fn check_with(self, start: &SceneInfo, end: &SceneInfo, rules: &Rules) -> bool {
        match self {
            Task::Rotate(b, side) => rotated(start.block(b), end.block(b), side),
            Task::Push(b, side) => pushed(start.block(b), end.block(b), side),
            Task::MoveSlider(Side::Left) => end.slide - start.slide > 0.15,
            Task::MoveSlider(Side::Right) => end.slide - start.slide < -0.15,
            Task::OpenDrawer => end.drawer - start.drawer > 0.12,
            Task::CloseDrawer => end.drawer - start.drawer < -0.12,
            Task::Lift(b, place) => lifted(start.block(b), end.block(b), place),
            Task::PlaceInSlider => placed(start, end, TableLink::Plank),
            Task::PlaceInDrawer => placed(start, end, TableLink::Drawer),
            Task::StackBlock => Block::ALL.iter().any(|&b| stacked(start.block(b), end.block(b))),
            Task::UnstackBlock => Block::ALL.iter().any(|&b| unstacked(start.block(b), end.block(b))),
            Task::TurnOnLightbulb => !start.lightbulb && end.lightbulb,
            Task::TurnOffLightbulb => start.lightbulb && !end.lightbulb,
            Task::TurnOnLed => !start.led && end.led,
            Task::TurnOffLed => start.led && !end.led,
            Task::PushIntoDrawer => {
                Block::ALL.iter().any(|&b| pushed_into_drawer(start.block(b), end.block(b), rules))
            }
        }
    }
}

fn rotated(s: &ObjectInfo, e: &ObjectInfo, side: Side) -> bool {
    if (e.pos - s.pos).norm() > 0.1 || e.contacts.bodies().without(Body::Robot).is_empty() {
        return false;
    }
    let d = euler_from_quaternion(&(e.orn * s.orn.inverse())).map(f64::to_degrees);
    let upright = d.x.abs() < 30.0 && d.y.abs() < 30.0;
    upright
        && match side {
            Side::Left => 60.0 < d.z && d.z < 180.0,
            Side::Right => -180.0 < d.z && d.z < -60.0,
        }
}

fn pushed(s: &ObjectInfo, e: &ObjectInfo, side: Side) -> bool {
    let (a, b) = (s.contacts.without_robot(), e.contacts.without_robot());
    let dx = e.pos.x - s.pos.x;
    !a.is_empty()
        && !b.is_empty()
        && a.is_subset(b)
        && match side {
            Side::Right => dx > 0.1,
            Side::Left => dx < -0.1,
        }
}

fn lifted(s: &ObjectInfo, e: &ObjectInfo, place: Place) -> bool {
    let (link, min_dz) = match place {
        Place::Table => (TableLink::Base, 0.05),
        Place::Slider => (TableLink::Plank, 0.03),
        Place::Drawer => (TableLink::Drawer, 0.05),
    };
    let held = e.contacts.bodies();
    e.pos.z - s.pos.z > min_dz
        && held.contains(Body::Robot)
        && held.len() == 1
        && s.contacts.contains(Part::Table(link))
}

fn placed(start: &SceneInfo, end: &SceneInfo, floor: TableLink) -> bool {
    let held = start.robot_contacts.bodies();
    if held.len() != 1 {
        return false;
    }
    Block::ALL.iter().any(|&b| {
        held.contains(Body::Block(b))
            && !end.robot_contacts.bodies().contains(Body::Block(b))
            && start.block(b).contacts.bodies() == BodySet(Body::Robot.bit())
            && end.block(b).contacts.contains(Part::Table(floor))
    })
}

fn stacked(s: &ObjectInfo, e: &ObjectInfo) -> bool {
    let (before, after) = (s.contacts.bodies(), e.contacts.bodies());
    before.blocks().is_empty() && !after.blocks().is_empty() && after.is_subset(BLOCK_BODIES) && e.still()
}

fn unstacked(s: &ObjectInfo, e: &ObjectInfo) -> bool {
    let (before, after) = (s.contacts.bodies(), e.contacts.bodies());
    !before.blocks().is_empty() && before.is_subset(BLOCK_BODIES) && after.blocks().is_empty() && s.still()
}

fn pushed_into_drawer(s: &ObjectInfo, e: &ObjectInfo, rules: &Rules) -> bool {
    // The start clause below already excludes the robot at the start; CALVIN never checks the end.
    let released = !rules.strict_push_into_drawer || !e.contacts.bodies().contains(Body::Robot);
    released
        && s.contacts == ContactSet::of(&[Part::Table(TableLink::Base)])
        && e.contacts.contains(Part::Table(TableLink::Drawer))
}

/// A set of tasks (a bitset over [`Task::ALL`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct TaskSet(u64);

impl TaskSet {
    /// Whether `task` is in the set.
    pub fn contains(self, task: Task) -> bool {
        self.0 & (1 << task.index()) != 0
    }
    /// The number of tasks.
    pub fn len(self) -> u32 {
        self.0.count_ones()
    }
    /// Whether the set is empty.
    pub fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// The tasks, in [`Task::ALL`] order.
    pub fn iter(self) -> impl Iterator<Item = Task> {
        Task::ALL.into_iter().enumerate().filter(move |(i, _)| self.0 & (1 << i) != 0).map(|(_, t)| t)
    }
}

/// Which reading of CALVIN's task definitions the oracle applies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct Rules {
    /// `push_into_drawer` also requires that the robot does not touch the block at the end, as
    /// CALVIN's docstring says. CALVIN's code tests the robot's uid against a set of (uid, link)
    /// pairs, which is never true, so there the robot may still hold the block (the default).
    pub strict_push_into_drawer: bool,
}

impl Rules {
    /// What CALVIN's code does.
    pub const CALVIN: Rules = Rules { strict_push_into_drawer: false };
    /// CALVIN's documented intent where its code differs.
    pub const STRICT: Rules = Rules { strict_push_into_drawer: true };
}

/// Every task that going from `start` to `end` accomplishes (CALVIN's `get_task_info`).
pub fn tasks(start: &SceneInfo, end: &SceneInfo) -> TaskSet {
    tasks_with(start, end, &Rules::CALVIN)
}

/// Every task that going from `start` to `end` accomplishes under `rules`.
pub fn tasks_with(start: &SceneInfo, end: &SceneInfo, rules: &Rules) -> TaskSet {
    let mut set = 0u64;
    for (i, t) in Task::ALL.iter().enumerate() {
        if t.check_with(start, end, rules) {
            set |= 1 << i;
        }
    }
    TaskSet(set)
}
