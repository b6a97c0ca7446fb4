//! CALVIN's scenes after their 0.8 global scaling (spec §1): the parts that bodies and contacts
//! are named by, the mechanisms' ranges and thresholds, the blocks and the sampling surfaces, and
//! what differs between scenes A, B, C and D ([`Layout`]).

/// Height of the desk's work surface (m).
pub const WORK_SURFACE_Z: f64 = 0.44;
/// Sliding door travel in scenes A and D: 0 = door on the right, 0.28 = fully left.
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

    /// Full extents (x, y, z) in scene D (m); [`Layout::block_size`] for the others.
    pub fn size(self) -> [f64; 3] {
        Scene::D.layout().block_size(self)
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
    /// CALVIN's link name (`base_link`, `plank_link`, ...).
    pub fn name(self) -> &'static str {
        match self {
            TableLink::Base => "base_link",
            TableLink::Plank => "plank_link",
            TableLink::Slide => "slide_link",
            TableLink::Drawer => "drawer_link",
            TableLink::Button => "button_link",
            TableLink::Switch => "switch_link",
            TableLink::Led => "led_link",
            TableLink::Light => "light_link",
        }
    }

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

/// Scene D's block-start surfaces (spec §1.5); [`Layout::surfaces`] for the others.
pub const SURFACES: [Surface; 3] = LAYOUT_D.surfaces;

/// CALVIN's block sizes (full extents, m).
const SMALL: [f64; 3] = [0.04, 0.04, 0.04];
const MIDDLE: [f64; 3] = [0.056, 0.04, 0.04];
const BIG: [f64; 3] = [0.08, 0.04, 0.04];

/// One of CALVIN's four scenes: its benchmark trains on A, B, C and tests on D.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Scene {
    /// `calvin_scene_A`.
    A,
    /// `calvin_scene_B`.
    B,
    /// `calvin_scene_C`.
    C,
    /// `calvin_scene_D`, the evaluation scene.
    #[default]
    D,
}

impl Scene {
    /// All scenes.
    pub const ALL: [Scene; 4] = [Scene::A, Scene::B, Scene::C, Scene::D];

    /// The scene's letter.
    pub fn letter(self) -> char {
        match self {
            Scene::A => 'A',
            Scene::B => 'B',
            Scene::C => 'C',
            Scene::D => 'D',
        }
    }

    /// CALVIN's name of the scene (`scene_info.npy`'s keys), e.g. `calvin_scene_D`.
    pub fn name(self) -> &'static str {
        match self {
            Scene::A => "calvin_scene_A",
            Scene::B => "calvin_scene_B",
            Scene::C => "calvin_scene_C",
            Scene::D => "calvin_scene_D",
        }
    }

    /// The scene named by its letter (`"A"`, any case) or CALVIN's name.
    pub fn from_name(name: &str) -> Option<Scene> {
        Scene::ALL
            .into_iter()
            .find(|s| name.eq_ignore_ascii_case(&s.letter().to_string()) || name == s.name())
    }

    /// What sets this scene apart.
    pub fn layout(self) -> &'static Layout {
        match self {
            Scene::A => &LAYOUT_A,
            Scene::B => &LAYOUT_B,
            Scene::C => &LAYOUT_C,
            Scene::D => &LAYOUT_D,
        }
    }
}

/// Where a scene's mechanisms sit and what its blocks and desk look like: the x of each joint
/// origin in CALVIN's `calvin_table_{A,B,C,D}.urdf` (× 0.8), the `surfaces` and block files of
/// `conf/scene/calvin_scene_*.yaml`, and the desk's wood (its `.mtl` textures). Heights, depths
/// and the desk's outline are the same in every scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layout {
    /// Which scene this is.
    pub scene: Scene,
    /// Block sizes, red, blue, pink (full extents, m).
    pub block_sizes: [[f64; 3]; 3],
    /// Block-start surfaces: table, slider_left, slider_right.
    pub surfaces: [Surface; 3],
    /// Shift along x of the cabinet (plank, walls, divider) from scene D's (m).
    pub cabinet_dx: f64,
    /// World x of the sliding door's joint origin (m).
    pub slide_x: f64,
    /// The sliding door's travel (m).
    pub slide_range: f64,
    /// World x of the drawer's joint origin (m).
    pub drawer_x: f64,
    /// World x of the button and its LED (m).
    pub button_x: f64,
    /// World x of the switch and its bulb (m).
    pub switch_x: f64,
    /// The desk's wood: base colour of the desk and plank (RGB in 0..1).
    pub wood: [f32; 3],
    /// The sliding door's and drawer's wood.
    pub front_wood: [f32; 3],
}

impl Layout {
    /// Full extents (x, y, z) of `block` in this scene (m).
    pub fn block_size(&self, block: Block) -> [f64; 3] {
        self.block_sizes[block.index()]
    }

    /// The drawer handle's (and every drawer part's) shift along x from scene D's (m).
    pub fn drawer_dx(&self) -> f64 {
        self.drawer_x - LAYOUT_D.drawer_x
    }

    /// The button's shift along x from scene D's (m).
    pub fn button_dx(&self) -> f64 {
        self.button_x - LAYOUT_D.button_x
    }

    /// The switch's shift along x from scene D's (m).
    pub fn switch_dx(&self) -> f64 {
        self.switch_x - LAYOUT_D.switch_x
    }

    /// The sliding door's shift along x from scene D's at joint value 0 (m).
    pub fn slide_dx(&self) -> f64 {
        self.slide_x - LAYOUT_D.slide_x
    }
}

/// CALVIN's textures: `dark_wood`, `light_wood` and `wood` as flat tones.
const DARK_WOOD: [f32; 3] = [0.42, 0.28, 0.17];
const LIGHT_WOOD: [f32; 3] = [0.86, 0.74, 0.56];
const WOOD: [f32; 3] = [0.66, 0.47, 0.29];

const LAYOUT_A: Layout = Layout {
    scene: Scene::A,
    block_sizes: [MIDDLE, BIG, SMALL],
    surfaces: [
        Surface { name: "table", x: [-0.2, 0.35], y: [-0.15, -0.03] },
        Surface { name: "slider_left", x: [-0.32, -0.16], y: [0.05, 0.12] },
        Surface { name: "slider_right", x: [-0.05, 0.13], y: [0.05, 0.12] },
    ],
    cabinet_dx: 0.0,
    slide_x: -0.10,
    slide_range: 0.28,
    drawer_x: 0.10,
    button_x: -0.28,
    switch_x: 0.30,
    wood: DARK_WOOD,
    front_wood: DARK_WOOD,
};

const LAYOUT_B: Layout = Layout {
    scene: Scene::B,
    block_sizes: [SMALL, BIG, MIDDLE],
    surfaces: [
        Surface { name: "table", x: [-0.35, 0.15], y: [-0.15, -0.03] },
        Surface { name: "slider_left", x: [-0.12, 0.06], y: [0.05, 0.12] },
        Surface { name: "slider_right", x: [0.15, 0.33], y: [0.05, 0.12] },
    ],
    cabinet_dx: 0.18,
    slide_x: 0.088,
    slide_range: 0.304,
    drawer_x: 0.18,
    button_x: 0.28,
    switch_x: -0.32,
    wood: LIGHT_WOOD,
    front_wood: LIGHT_WOOD,
};

const LAYOUT_C: Layout = Layout {
    scene: Scene::C,
    block_sizes: [BIG, SMALL, MIDDLE],
    surfaces: [
        Surface { name: "table", x: [0.0, 0.35], y: [-0.15, -0.03] },
        Surface { name: "slider_left", x: [-0.12, 0.06], y: [0.05, 0.12] },
        Surface { name: "slider_right", x: [0.15, 0.30], y: [0.05, 0.12] },
    ],
    cabinet_dx: 0.18,
    slide_x: 0.06,
    slide_range: 0.24,
    drawer_x: 0.10,
    button_x: -0.12,
    switch_x: -0.32,
    wood: WOOD,
    front_wood: DARK_WOOD,
};

const LAYOUT_D: Layout = Layout {
    scene: Scene::D,
    block_sizes: [MIDDLE, SMALL, BIG],
    surfaces: [
        Surface { name: "table", x: [0.0, 0.35], y: [-0.15, -0.03] },
        Surface { name: "slider_left", x: [-0.32, -0.16], y: [0.05, 0.12] },
        Surface { name: "slider_right", x: [-0.05, 0.13], y: [0.05, 0.12] },
    ],
    cabinet_dx: 0.0,
    slide_x: -0.10,
    slide_range: 0.28,
    drawer_x: 0.18,
    button_x: -0.12,
    switch_x: 0.30,
    wood: DARK_WOOD,
    front_wood: DARK_WOOD,
};
