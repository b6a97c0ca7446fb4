//! CALVIN's four scenes: each places its mechanisms, cabinet and block sizes where
//! `calvin_table_{A,B,C,D}.urdf` (× 0.8) and `conf/scene/calvin_scene_*.yaml` put them, samples
//! starts on its own surfaces, and looks different to the static camera.

use tabletop::camera::Camera;
use tabletop::oracle::Part;
use tabletop::render::RgbdImage;
use tabletop::scene::{Block, Scene, TableLink};
use tabletop::world::World;
use tabletop::TabletopEnv;

/// Unscaled x of the joint origins in CALVIN's URDFs: button, switch, slide, drawer, plank;
/// and the slide's upper limit.
const URDF_X: [(Scene, [f64; 5], f64); 4] = [
    (Scene::A, [-0.35, 0.375, -0.125, 0.125, -0.125], 0.35),
    (Scene::B, [0.35, -0.40, 0.11, 0.225, 0.10], 0.38),
    (Scene::C, [-0.15, -0.40, 0.075, 0.125, 0.10], 0.30),
    (Scene::D, [-0.15, 0.375, -0.125, 0.225, -0.125], 0.35),
];

#[test]
fn each_scene_has_calvins_joint_origins_and_block_sizes() {
    for (scene, [button, switch, slide, drawer, plank], slide_limit) in URDF_X {
        let l = scene.layout();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-9;
        assert!(close(l.button_x, 0.8 * button), "{scene:?} button");
        assert!(close(l.switch_x, 0.8 * switch), "{scene:?} switch");
        assert!(close(l.slide_x, 0.8 * slide), "{scene:?} slide");
        assert!(close(l.drawer_x, 0.8 * drawer), "{scene:?} drawer");
        assert!(close(l.cabinet_dx, 0.8 * (plank - -0.125)), "{scene:?} plank");
        assert!(close(l.slide_range, 0.8 * slide_limit), "{scene:?} slide range");
    }
    // `movable_objects` files: block_<colour>_<size>.urdf.
    let sizes = |s: Scene| Block::ALL.map(|b| s.layout().block_size(b)[0]);
    assert_eq!(sizes(Scene::A), [0.056, 0.08, 0.04]);
    assert_eq!(sizes(Scene::B), [0.04, 0.08, 0.056]);
    assert_eq!(sizes(Scene::C), [0.08, 0.04, 0.056]);
    assert_eq!(sizes(Scene::D), [0.056, 0.04, 0.08]);
    assert_eq!(Scene::from_name("b"), Some(Scene::B));
    assert_eq!(Scene::from_name("calvin_scene_C"), Some(Scene::C));
    assert_eq!(Scene::from_name("E"), None);
}

/// What a block dropped at (x, y) comes to rest on.
fn rests_on(scene: Scene, x: f64, y: f64) -> Vec<Part> {
    let far = [([0.35, -0.16, 0.46], 0.0), ([0.0, -0.16, 0.46], 0.0)];
    let mut world = World::in_scene(scene, Some([([x, y, 0.50], 0.0), far[0], far[1]]));
    for _ in 0..120 {
        world.step_physics();
    }
    let info = world.scene_info();
    let c = info.block(Block::Red).contacts;
    [TableLink::Base, TableLink::Plank, TableLink::Button]
        .iter()
        .map(|&l| Part::Table(l))
        .filter(|&p| c.contains(p))
        .collect()
}

#[test]
fn the_cabinet_and_the_button_sit_where_each_scene_has_them() {
    // x 0.25 inside the cabinet is the plank in B and C (cabinet moved right), the desk in A and D.
    for scene in Scene::ALL {
        let on = rests_on(scene, 0.25, 0.09);
        let expected = if matches!(scene, Scene::B | Scene::C) { TableLink::Plank } else { TableLink::Base };
        assert_eq!(on, vec![Part::Table(expected)], "{scene:?}");
        // A block dropped onto the scene's button lands on the button.
        let on = rests_on(scene, scene.layout().button_x, -0.12);
        assert!(on.contains(&Part::Table(TableLink::Button)), "{scene:?}: {on:?}");
    }
}

#[test]
fn sampled_starts_use_each_scenes_surfaces() {
    for scene in Scene::ALL {
        let mut env = TabletopEnv::in_scene(scene);
        let surfaces = scene.layout().surfaces;
        for seed in 0..20 {
            let obs = env.reset(seed).unwrap();
            for b in Block::ALL {
                let k = 6 + 6 * b.index();
                let (x, y) = (obs.scene_obs[k], obs.scene_obs[k + 1]);
                let inside = surfaces.iter().any(|s| {
                    (s.x[0] - 0.02..=s.x[1] + 0.02).contains(&x)
                        && (s.y[0] - 0.02..=s.y[1] + 0.02).contains(&y)
                });
                assert!(inside, "{scene:?} seed {seed}: {b:?} at ({x:.3}, {y:.3})");
            }
        }
        assert_eq!(env.scene(), scene);
    }
}

#[test]
fn the_static_camera_tells_the_scenes_apart() {
    let mut images = Vec::new();
    for scene in Scene::ALL {
        let world = World::in_scene(scene, None);
        let hand = nalgebra::Isometry3::identity();
        let mut a = RgbdImage::for_camera(&Camera::static_camera());
        let mut b = RgbdImage::for_camera(&Camera::gripper_camera(&hand));
        let mut tris = Vec::new();
        world.render_cameras(&mut tris, &mut a, &mut b);
        images.push(a);
    }
    for i in 0..4 {
        for j in i + 1..4 {
            let differing =
                images[i].rgb.chunks(3).zip(images[j].rgb.chunks(3)).filter(|(p, q)| p != q).count();
            // Hundreds of pixels at least: moved mechanisms (A vs D) or other wood (B, C).
            assert!(differing > 400, "{:?} vs {:?}: {differing} pixels differ", Scene::ALL[i], Scene::ALL[j]);
        }
    }
}
