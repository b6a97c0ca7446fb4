//! Scene D of CALVIN after its 0.8 global scaling (spec §1): the parts that bodies and contacts
//! are named by, the mechanisms' ranges and thresholds, the blocks and the sampling surfaces.

/// Height of the desk's work surface (m).
pub const WORK_SURFACE_Z: f64 = 0.44;
/// Sliding door travel: 0 = door on the right, 0.28 = fully left.
pub const SLIDE_RANGE: f64 = 0.28;
/// Drawer travel toward the robot: 0 = closed.
pub const DRAWER_RANGE: f64 = 0.22;
/// Button travel (down).
pub const BUTTON_RANGE: f64 = 0.02;
/// The button counts as pressed beyond half its travel.
pub const BUTTON_THRESHOLD: f64 = 0.01;
/// Switch travel (up and back).
pub const SWITCH_RANGE: f64 = 0.088;
/// The bulb is on exactly while the switch is beyond half its travel.
pub const SWITCH_THRESHOLD: f64 = 0.044;
/// Resistance of the slider, drawer and switch joints, and the button's spring force (N).
pub const JOINT_FRICTION_FORCE: f64 = 4.0;
/// Every block's mass (kg).
pub const BLOCK_MASS: f64 = 1.0;
/// Blocks' lateral friction coefficient.
pub const BLOCK_FRICTION: f64 = 0.7;

/// One of the three blocks, in scene_obs order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Block {
    /// The red block (scene D: "middle").
    Red,
    /// The blue block (scene D: "small").
    Blue,
    /// The pink block (scene D: "big").
    Pink,
}

impl Block {
    /// All blocks in scene_obs order.
    pub const ALL: [Block; 3] = [Block::Red, Block::Blue, Block::Pink];

    /// The colour's name as CALVIN's task names spell it.
    pub fn name(self) -> &'static str {
        match self {
            Block::Red => "red",
            Block::Blue => "blue",
            Block::Pink => "pink",
        }
    }

    /// Full extents (x, y, z) in scene D (m).
    pub fn size(self) -> [f64; 3] {
        match self {
            Block::Red => [0.056, 0.04, 0.04],
            Block::Blue => [0.04, 0.04, 0.04],
            Block::Pink => [0.08, 0.04, 0.04],
        }
    }

    /// Render colour (RGB in 0..1).
    pub fn color(self) -> [f64; 3] {
        match self {
            Block::Red => [1.0, 0.0, 0.0],
            Block::Blue => [0.0, 0.0, 1.0],
            Block::Pink => [1.0, 0.0, 1.0],
        }
    }

    /// Position in [`Block::ALL`].
    pub fn index(self) -> usize {
        self as usize
    }
}

/// A link of the desk (CALVIN's table body), as contact sets name it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum TableLink {
    /// The desk itself (CALVIN's `base_link`, link index −1): the work surface.
    Base,
    /// The cabinet floor under the sliding door (`plank_link`).
    Plank,
    /// The sliding door (`slide_link`).
    Slide,
    /// The drawer (`drawer_link`).
    Drawer,
    /// The push button (`button_link`).
    Button,
    /// The slide switch (`switch_link`).
    Switch,
    /// The green LED bar (`led_link`).
    Led,
    /// The light bulb (`light_link`).
    Light,
}

impl TableLink {
    /// All desk links.
    pub const ALL: [TableLink; 8] = [
        TableLink::Base,
        TableLink::Plank,
        TableLink::Slide,
        TableLink::Drawer,
        TableLink::Button,
        TableLink::Switch,
        TableLink::Led,
        TableLink::Light,
    ];
}

/// Number of robot links contacts can name: 0-6 arm, 7 flange, 8 hand, 9-12 fingers and tips,
/// 13-15 frames (grasp target, gripper camera, TCP), as CALVIN's PyBullet indices.
pub const ROBOT_LINKS: u8 = 16;

/// A sampling box for block starts: x and y ranges, at z = [`SURFACE_Z`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// CALVIN's surface name.
    pub name: &'static str,
    /// [min, max] x (m).
    pub x: [f64; 2],
    /// [min, max] y (m).
    pub y: [f64; 2],
}

/// Height at which blocks are placed before they settle (m).
pub const SURFACE_Z: f64 = 0.46;

/// Scene D's block-start surfaces (spec §1.5).
pub const SURFACES: [Surface; 3] = [
    Surface { name: "table", x: [0.0, 0.35], y: [-0.15, -0.03] },
    Surface { name: "slider_left", x: [-0.32, -0.16], y: [0.05, 0.12] },
    Surface { name: "slider_right", x: [-0.05, 0.13], y: [0.05, 0.12] },
];
