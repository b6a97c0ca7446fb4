//! The physical scene: blocks rest at CALVIN's measured heights, a friction grasp lifts a block
//! (and the oracle sees it), the drawer follows the hand, the button toggles the LED.

use nalgebra::{Isometry3, Translation3, Vector3};
use tabletop::oracle::{tasks, Task};
use tabletop::scene::Block;
use tabletop::world::World;

fn settle(world: &mut World, steps: usize) {
    for _ in 0..steps {
        let q = world.joints();
        world.step_joints(&q);
    }
}

/// Drive the TCP in straight 1.5 cm steps to `p` (orientation kept), then hold for `hold` steps.
fn move_to(world: &mut World, p: [f64; 3], gripper: f64, hold: usize) {
    let rot = world.tcp().rotation;
    for _ in 0..200 {
        let now = world.tcp().translation.vector;
        let d = Vector3::from(p) - now;
        if d.norm() < 1e-3 {
            break;
        }
        let step = if d.norm() > 0.015 { d.normalize() * 0.015 } else { d };
        world.step_tcp(&Isometry3::from_parts(Translation3::from(now + step), rot), gripper);
    }
    for _ in 0..hold {
        world.step_tcp(&Isometry3::from_parts(Translation3::from(Vector3::from(p)), rot), gripper);
    }
}

#[test]
fn blocks_rest_at_calvins_heights() {
    let mut world = World::new(Some([
        ([0.05, -0.12, 0.47], 0.3),
        ([-0.24, 0.09, 0.47], 0.0),
        ([0.23, -0.12, 0.47], 1.0),
    ]));
    settle(&mut world, 30);
    let z = |b| world.block_pose(b).translation.vector.z;
    assert!((z(Block::Red) - 0.46).abs() < 2e-3, "on the table: {}", z(Block::Red));
    assert!((z(Block::Blue) - 0.461).abs() < 2e-3, "on the plank: {}", z(Block::Blue));
    let info = world.scene_info();
    assert!(
        info.block(Block::Blue)
            .contacts
            .contains(tabletop::oracle::Part::Table(tabletop::scene::TableLink::Plank)),
        "{:?} z {}",
        info.block(Block::Blue),
        z(Block::Blue)
    );
    assert!(info
        .block(Block::Red)
        .contacts
        .contains(tabletop::oracle::Part::Table(tabletop::scene::TableLink::Base)));
    assert!(info.block(Block::Red).lin_vel.norm() < 0.01);
}

#[test]
fn a_friction_grasp_lifts_a_block_and_the_oracle_sees_it() {
    let mut world = World::new(None);
    settle(&mut world, 10);
    let start = world.scene_info();
    let red = world.block_pose(Block::Red).translation.vector;
    move_to(&mut world, [red.x, red.y, red.z + 0.08], 1.0, 5);
    move_to(&mut world, [red.x, red.y, red.z], 1.0, 5);
    move_to(&mut world, [red.x, red.y, red.z], -1.0, 15);
    move_to(&mut world, [red.x, red.y, red.z + 0.12], -1.0, 10);
    let lifted = world.block_pose(Block::Red).translation.vector;
    assert!(lifted.z > red.z + 0.08, "the block came up: {} -> {}", red.z, lifted.z);
    let end = world.scene_info();
    assert!(
        tasks(&start, &end).contains(Task::Lift(Block::Red, tabletop::oracle::Place::Table)),
        "{:?}",
        end.block(Block::Red).contacts
    );
}

#[test]
fn observations_have_calvins_layout() {
    let world = World::new(None);
    let r = world.robot_obs();
    assert!((r[0] - 0.02587).abs() < 1e-4 && (r[1] + 0.23131).abs() < 1e-4 && (r[2] - 0.57128).abs() < 1e-4);
    assert!((r[3] - 3.09045).abs() < 1e-4 && (r[5] - 1.50014).abs() < 1e-4);
    assert!((r[6] - 0.08).abs() < 2e-3, "open gripper width {}", r[6]);
    // q0, less what the motors give to gravity in the reset's physics step.
    assert!(r[7..14].iter().zip(tabletop::panda::Q0).all(|(a, b)| (a - b).abs() < 1e-4), "{:?}", &r[7..14]);
    assert_eq!(r[14], 1.0);
    let s = world.scene_obs();
    assert!(s[..6].iter().all(|&v| v.abs() < 1e-3), "closed, off: {:?}", &s[..6]);
    // Red at CALVIN's eval spot (0.05, -0.12) with yaw 1.57.
    assert!((s[6] - 0.05).abs() < 2e-3 && (s[7] + 0.12).abs() < 2e-3 && (s[11] - 1.57).abs() < 1e-2);
}

#[test]
fn pressing_the_button_toggles_the_led_once_per_press() {
    let mut world = World::new(None);
    let (bx, by) = (-0.12, -0.12);
    for press in 0..2 {
        move_to(&mut world, [bx, by, 0.53], -1.0, 3);
        move_to(&mut world, [bx, by, 0.472], -1.0, 5);
        assert!(world.mechanism_joints()[2] > 0.01, "pressed: {:?}", world.mechanism_joints());
        move_to(&mut world, [bx, by, 0.53], -1.0, 10);
        assert!(world.mechanism_joints()[2] < 0.005, "springs back: {:?}", world.mechanism_joints());
        assert_eq!(world.lights().1, press == 0, "after press {press}");
    }
}

#[test]
fn the_drawer_follows_a_grasped_handle() {
    let mut world = World::new(None);
    // The default orientation closes the fingers along x, across the handle's 4 cm bar.
    let turned = world.tcp().rotation;
    let go = |world: &mut World, p: [f64; 3], g: f64, n: usize| {
        for _ in 0..n {
            let now = world.tcp().translation.vector;
            let d = Vector3::from(p) - now;
            let step = if d.norm() > 0.015 { d.normalize() * 0.015 } else { d };
            world.step_tcp(&Isometry3::from_parts(Translation3::from(now + step), turned), g);
        }
    };
    go(&mut world, [0.18, -0.2325, 0.45], 1.0, 40);
    go(&mut world, [0.18, -0.2325, 0.355], 1.0, 20);
    go(&mut world, [0.18, -0.2325, 0.355], -1.0, 15);
    // Pull at up to 1 cm per step (0.3 m/s), as the experts do: a 4 kg drawer jerked to 0.45 m/s
    // in one step needs more than the fingers' friction.
    for _ in 0..25 {
        let now = world.tcp().translation.vector;
        world.step_tcp(
            &Isometry3::from_parts(Translation3::from(now + Vector3::new(0.0, -0.01, 0.0)), turned),
            -1.0,
        );
    }
    let drawer = world.mechanism_joints()[1];
    assert!(drawer > 0.12, "pulled open: {drawer}");
}

#[test]
fn the_same_inputs_give_the_same_bytes() {
    let run = || {
        let mut w = World::new(None);
        move_to(&mut w, [0.05, -0.12, 0.52], 1.0, 0);
        move_to(&mut w, [0.05, -0.12, 0.46], -1.0, 10);
        (w.robot_obs(), w.scene_obs())
    };
    let (a, b) = (run(), run());
    assert_eq!(a.0.map(f64::to_bits), b.0.map(f64::to_bits));
    assert_eq!(a.1.map(f64::to_bits), b.1.map(f64::to_bits));
}

#[test]
fn the_static_camera_sees_the_blocks_where_they_are() {
    use tabletop::camera::Camera;
    use tabletop::render::RgbdImage;
    let world = World::new(None);
    let (mut tris, mut stat, mut grip) = (Vec::new(), RgbdImage::new(200, 200), RgbdImage::new(84, 84));
    world.render_cameras(&mut tris, &mut stat, &mut grip);
    let cam = Camera::static_camera();
    for (b, channel) in [(Block::Red, 0), (Block::Blue, 2)] {
        let top = world.block_pose(b) * nalgebra::Point3::new(0.0, 0.0, 0.02);
        let (u, v, d) = cam.project(&top).unwrap();
        let px = stat.pixel(u as usize, v as usize);
        assert!(px[channel] > 100 && px[1] < 30, "{b:?} at ({u}, {v}) looks {px:?}");
        assert!((stat.depth_at(u as usize, v as usize) as f64 - d).abs() < 0.01);
    }
    // The desk fills the middle of the image; nothing is at the far plane there.
    assert!(stat.depth_at(100, 100) < 5.0);
    // The gripper camera at q0 looks down at the desk's front edge and the ground: all in range.
    assert!(grip.depth.iter().all(|&d| d > 0.01 && d <= 2.0));
}
