//! The 34-task oracle on hand-built start/end snapshots: each task fires on a change that does
//! it (and nothing else fires), and not on the near misses CALVIN's thresholds exclude.

use nalgebra::{UnitQuaternion, Vector3};
use std::collections::HashSet;
use tabletop::oracle::{tasks, tasks_with, ContactSet, ObjectInfo, Part, Rules, SceneInfo, Task};
use tabletop::scene::{Block, Scene, TableLink};

const BASE: Part = Part::Table(TableLink::Base);
const PLANK: Part = Part::Table(TableLink::Plank);
const DRAWER: Part = Part::Table(TableLink::Drawer);
const FINGERS: [Part; 2] = [Part::Robot(9), Part::Robot(11)];

/// Red and blue on the table, pink in the left slider compartment; everything closed and off.
fn scene() -> SceneInfo {
    SceneInfo {
        blocks: [
            ObjectInfo::resting([0.05, -0.12, 0.46], 1.57, ContactSet::of(&[BASE])),
            ObjectInfo::resting([0.23, -0.12, 0.46], 0.0, ContactSet::of(&[BASE])),
            ObjectInfo::resting([-0.24, 0.09, 0.461], 1.57, ContactSet::of(&[PLANK])),
        ],
        slide: 0.0,
        drawer: 0.0,
        button: 0.0,
        switch: 0.0,
        lightbulb: false,
        led: false,
        robot_contacts: ContactSet::EMPTY,
        scene: Scene::D,
    }
}

fn names(s: &SceneInfo, e: &SceneInfo) -> Vec<&'static str> {
    tasks(s, e).iter().map(Task::name).collect()
}

fn block(s: &mut SceneInfo, b: Block) -> &mut ObjectInfo {
    &mut s.blocks[b.index()]
}

fn turn(o: &mut ObjectInfo, roll_deg: f64, pitch_deg: f64, yaw_deg: f64) {
    let d = UnitQuaternion::from_euler_angles(
        roll_deg.to_radians(),
        pitch_deg.to_radians(),
        yaw_deg.to_radians(),
    );
    o.orn = d * o.orn;
}

/// `b` held in the air by the fingers, `dz` above where it started.
fn held(s: &mut SceneInfo, b: Block, dz: f64) {
    let o = block(s, b);
    o.pos.z += dz;
    o.contacts = ContactSet::of(&FINGERS);
    s.robot_contacts = ContactSet::of(&[Part::Block(b)]);
}

/// `calvin_models/conf/callbacks/rollout/tasks/new_playtable_tasks.yaml`'s keys, in file order:
/// CALVIN's `task_to_id` numbers the tasks so.
const CALVIN_TASK_TABLE: [&str; 34] = [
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

#[test]
fn task_ids_are_calvins_task_to_id() {
    for (id, name) in CALVIN_TASK_TABLE.iter().enumerate() {
        let task = Task::from_name(name).unwrap();
        assert_eq!(task.index(), id, "{name}");
        assert_eq!(task.name(), *name);
    }
}

#[test]
fn there_are_34_tasks_with_calvins_unique_names() {
    let names: HashSet<_> = Task::ALL.iter().map(|t| t.name()).collect();
    assert_eq!(names.len(), 34);
    for t in Task::ALL {
        assert_eq!(Task::from_name(t.name()), Some(t));
    }
    assert_eq!(Task::from_name("open_the_drawer"), None);
}

#[test]
fn nothing_changed_means_no_task() {
    assert!(tasks(&scene(), &scene()).is_empty());
}

#[test]
fn rotate_needs_60_degrees_about_the_vertical_while_resting_nearby() {
    let s = scene();
    for (yaw, want) in
        [(90.0, "rotate_red_block_left"), (-90.0, "rotate_red_block_right"), (170.0, "rotate_red_block_left")]
    {
        let mut e = scene();
        turn(block(&mut e, Block::Red), 0.0, 0.0, yaw);
        block(&mut e, Block::Red).contacts.insert(FINGERS[0]);
        assert_eq!(names(&s, &e), vec![want], "yaw {yaw}");
    }
    let near_misses: [fn(&mut ObjectInfo); 4] = [
        |o| turn(o, 0.0, 0.0, 55.0),  // below the 60° threshold
        |o| turn(o, 35.0, 0.0, 90.0), // tipped over by more than 30°
        |o| {
            turn(o, 0.0, 0.0, 90.0);
            o.pos.x += 0.11; // moved more than 10 cm
        },
        |o| {
            turn(o, 0.0, 0.0, 90.0);
            o.contacts = ContactSet::of(&FINGERS); // still in the hand, resting on nothing
        },
    ];
    for (k, miss) in near_misses.iter().enumerate() {
        let mut e = scene();
        miss(block(&mut e, Block::Red));
        assert!(!tasks(&s, &e).contains(Task::Rotate(Block::Red, tabletop::oracle::Side::Left)), "miss {k}");
        assert!(names(&s, &e).iter().all(|n| !n.starts_with("rotate")), "miss {k}: {:?}", names(&s, &e));
    }
}

#[test]
fn push_needs_10_cm_along_x_keeping_the_supports() {
    let s = scene();
    for (dx, want) in [(0.12, "push_blue_block_right"), (-0.12, "push_blue_block_left")] {
        let mut e = scene();
        let o = block(&mut e, Block::Blue);
        o.pos.x += dx;
        o.contacts.insert(FINGERS[1]);
        assert_eq!(names(&s, &e), vec![want]);
    }
    let mut short = scene();
    block(&mut short, Block::Blue).pos.x += 0.09;
    assert!(tasks(&s, &short).is_empty());
    // Carried through the air: the end has no support left.
    let mut carried = scene();
    held(&mut carried, Block::Blue, 0.0);
    block(&mut carried, Block::Blue).pos.x += 0.12;
    assert!(names(&s, &carried).iter().all(|n| !n.starts_with("push")));
    // Moved from the table onto the plank: the start's supports are not kept.
    let mut elsewhere = scene();
    let o = block(&mut elsewhere, Block::Blue);
    o.pos.x += 0.12;
    o.contacts = ContactSet::of(&[PLANK]);
    assert!(tasks(&s, &elsewhere).is_empty());
}

#[test]
fn slider_and_drawer_need_15_and_12_cm() {
    let mut s = scene();
    let mut e = scene();
    e.slide = 0.2;
    assert_eq!(names(&s, &e), vec!["move_slider_left"]);
    e.slide = 0.14;
    assert!(tasks(&s, &e).is_empty());
    s.slide = 0.28;
    e.slide = 0.05;
    assert_eq!(names(&s, &e), vec!["move_slider_right"]);

    let (mut s, mut e) = (scene(), scene());
    e.drawer = 0.2;
    assert_eq!(names(&s, &e), vec!["open_drawer"]);
    e.drawer = 0.11;
    assert!(tasks(&s, &e).is_empty());
    s.drawer = 0.22;
    e.drawer = 0.05;
    assert_eq!(names(&s, &e), vec!["close_drawer"]);
}

#[test]
fn lift_needs_height_only_the_robot_holding_and_the_named_start_surface() {
    let s = scene();
    let mut e = scene();
    held(&mut e, Block::Red, 0.06);
    assert_eq!(names(&s, &e), vec!["lift_red_block_table"]);
    let mut low = scene();
    held(&mut low, Block::Red, 0.04);
    assert!(tasks(&s, &low).is_empty(), "5 cm for the table");
    let mut dragged = scene();
    held(&mut dragged, Block::Red, 0.06);
    block(&mut dragged, Block::Red).contacts.insert(BASE);
    assert!(tasks(&s, &dragged).is_empty(), "still touching the table");
    // The slider needs only 3 cm.
    let mut pink = scene();
    held(&mut pink, Block::Pink, 0.035);
    assert_eq!(names(&s, &pink), vec!["lift_pink_block_slider"]);
    // From the drawer: 5 cm again.
    let mut s = scene();
    s.drawer = 0.22;
    block(&mut s, Block::Blue).contacts = ContactSet::of(&[DRAWER]);
    let mut e = s;
    held(&mut e, Block::Blue, 0.06);
    assert_eq!(names(&s, &e), vec!["lift_blue_block_drawer"]);
    let mut e = s;
    held(&mut e, Block::Blue, 0.04);
    assert!(tasks(&s, &e).is_empty());
}

#[test]
fn place_needs_a_held_block_let_go_onto_the_floor() {
    for (floor, want) in [(PLANK, "place_in_slider"), (DRAWER, "place_in_drawer")] {
        let mut s = scene();
        held(&mut s, Block::Red, 0.1);
        let mut e = scene();
        let o = block(&mut e, Block::Red);
        o.contacts = ContactSet::of(&[floor]);
        o.pos = s.blocks[0].pos; // lowered and released where it was held: no other task
        assert_eq!(names(&s, &e), vec![want]);
        // Still touching the fingers at the end: not placed.
        let mut touching = e;
        touching.robot_contacts = ContactSet::of(&[Part::Block(Block::Red)]);
        assert!(!tasks(&s, &touching).iter().any(|t| t.name() == want));
        // At the start the block was not in the air (also on the table).
        let mut s2 = s;
        block(&mut s2, Block::Red).contacts.insert(BASE);
        assert!(!tasks(&s2, &e).iter().any(|t| t.name() == want));
        // The robot touched two things at the start.
        let mut s3 = s;
        s3.robot_contacts.insert(Part::Block(Block::Blue));
        assert!(!tasks(&s3, &e).iter().any(|t| t.name() == want));
    }
}

#[test]
fn stack_and_unstack_need_blocks_only_and_stillness() {
    let s = scene();
    let mut e = scene();
    let blue = block(&mut e, Block::Blue);
    blue.pos = Vector3::new(0.05, -0.12, 0.50);
    blue.contacts = ContactSet::of(&[Part::Block(Block::Red)]);
    block(&mut e, Block::Red).contacts.insert(Part::Block(Block::Blue));
    assert_eq!(names(&s, &e), vec!["stack_block"]);
    let mut moving = e;
    block(&mut moving, Block::Blue).lin_vel.z = -1.2;
    assert!(tasks(&s, &moving).is_empty(), "still falling");
    let mut in_hand = e;
    block(&mut in_hand, Block::Blue).contacts.insert(FINGERS[0]);
    assert!(tasks(&s, &in_hand).is_empty(), "still held");

    // Unstack: the stacked state is the start; taking blue off to the table ends it.
    let back = scene();
    assert_eq!(names(&e, &back), vec!["unstack_block"]);
    let mut spinning = e;
    block(&mut spinning, Block::Blue).ang_vel.x = 1.5;
    assert!(tasks(&spinning, &back).is_empty(), "the start must be at rest");
}

#[test]
fn lights_fire_on_their_logical_state_changing() {
    let s = scene();
    let mut e = scene();
    e.lightbulb = true;
    assert_eq!(names(&s, &e), vec!["turn_on_lightbulb"]);
    assert_eq!(names(&e, &s), vec!["turn_off_lightbulb"]);
    let mut e = scene();
    e.led = true;
    assert_eq!(names(&s, &e), vec!["turn_on_led"]);
    assert_eq!(names(&e, &s), vec!["turn_off_led"]);
    // The switch or button joint alone is not the light.
    let mut e = scene();
    e.switch = 0.088;
    e.button = 0.02;
    assert!(tasks(&s, &e).is_empty());
}

#[test]
fn push_into_drawer_needs_a_table_start_and_ignores_the_robot_at_the_end_as_calvin_does() {
    let mut s = scene();
    s.drawer = 0.22;
    let mut e = s;
    let o = block(&mut e, Block::Red);
    o.pos = Vector3::new(0.1, -0.12, 0.34);
    o.contacts = ContactSet::of(&[DRAWER]);
    assert_eq!(names(&s, &e), vec!["push_into_drawer"]);
    // CALVIN's code tests the robot's uid against (uid, link) pairs, so a hand still on the
    // block at the end does not matter there; the strict reading (its docstring's) refuses it.
    let mut pushed_by_hand = e;
    block(&mut pushed_by_hand, Block::Red).contacts.insert(FINGERS[0]);
    assert_eq!(names(&s, &pushed_by_hand), vec!["push_into_drawer"]);
    assert!(tasks_with(&s, &pushed_by_hand, &Rules::STRICT).is_empty());
    assert_eq!(tasks_with(&s, &e, &Rules::STRICT), tasks(&s, &e));
    let mut held_at_start = s;
    block(&mut held_at_start, Block::Red).contacts.insert(FINGERS[0]);
    assert!(tasks(&held_at_start, &e).is_empty(), "the start clause excludes the robot in both readings");
    let mut s2 = s;
    block(&mut s2, Block::Red).contacts.insert(Part::Block(Block::Blue));
    assert!(tasks(&s2, &e).is_empty(), "the start must touch the table only");
}
