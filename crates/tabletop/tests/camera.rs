//! Golden projection tests for CALVIN's cameras against an analytic pinhole written out here from
//! the spec's numbers, and rasteriser checks: silhouettes, depth, occlusion, clipping, background.

use nalgebra::{Isometry3, Point3, Vector3};
use tabletop::camera::Camera;
use tabletop::panda::{q0, Panda};
use tabletop::render::{push_box, render, Lighting, RgbdImage, Triangle};

/// The pinhole of spec §3 written out independently: pixel (u, v) and eye-space depth.
fn pinhole(
    eye: [f64; 3],
    target: [f64; 3],
    up: [f64; 3],
    f_px: f64,
    size: f64,
    p: [f64; 3],
) -> (f64, f64, f64) {
    let v = |a: [f64; 3]| Vector3::from(a);
    let fwd = (v(target) - v(eye)).normalize();
    let right = fwd.cross(&v(up)).normalize();
    let true_up = right.cross(&fwd);
    let d = v(p) - v(eye);
    let z = d.dot(&fwd);
    (size / 2.0 + f_px * d.dot(&right) / z, size / 2.0 - f_px * d.dot(&true_up) / z, z)
}

const EYE: [f64; 3] = [2.871459, -2.166602, 2.555160];
const TARGET: [f64; 3] = [-0.026242, -0.030233, 0.392000];
const UP: [f64; 3] = [0.404140, 0.226298, 0.886262];

#[test]
fn focal_lengths_are_calvins() {
    assert!((Camera::static_camera().focal_px() - 1143.0).abs() < 0.1);
    let g = Camera::gripper_camera(&Panda::default().frames(&q0()).hand);
    assert!((g.focal_px() - 54.74).abs() < 0.01);
}

#[test]
fn static_camera_projects_like_the_analytic_pinhole() {
    let cam = Camera::static_camera();
    let (u, v, d) = cam.project(&Point3::from(TARGET)).unwrap();
    assert!((u - 100.0).abs() < 1e-9 && (v - 100.0).abs() < 1e-9 && (d - 4.2).abs() < 1e-3);
    // The corners of the red block resting at CALVIN's eval spot, and desk corners.
    let mut points = vec![];
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for z in [0.44, 0.48] {
                points.push([0.05 + sx * 0.028, -0.12 + sy * 0.02, z]);
            }
        }
    }
    points.extend([[-0.3, -0.15, 0.44], [0.3, 0.15, 0.44], [0.30, 0.16, 0.67]]);
    for p in points {
        let (u, v, d) = cam.project(&Point3::from(p)).unwrap();
        let (eu, ev, ed) = pinhole(EYE, TARGET, UP, 1143.0, 200.0, p);
        // 1143.0 is the spec's rounded focal length: allow its rounding at ~40 px off-centre.
        assert!(
            (u - eu).abs() < 0.01 && (v - ev).abs() < 0.01 && (d - ed).abs() < 1e-9,
            "{p:?}: {u},{v} vs {eu},{ev}"
        );
        assert!((0.0..200.0).contains(&u) && (0.0..200.0).contains(&v), "the desk is in view: {p:?}");
    }
}

#[test]
fn gripper_camera_sits_where_calvin_measured_it() {
    let hand = Panda::default().frames(&q0()).hand;
    let cam = Camera::gripper_camera(&hand);
    assert!((cam.eye.coords - Vector3::new(0.0114, -0.3346, 0.7081)).amax() < 1e-3, "{}", cam.eye);
    // It looks mostly along the fingers (down), tilted 15.5° toward the hand's +x.
    let fwd = (cam.target - cam.eye).normalize();
    let fingers = hand.rotation * Vector3::z();
    assert!((fwd.dot(&fingers).acos().to_degrees() - 15.5).abs() < 0.5);
}

fn block_scene(center: [f64; 3], half: [f64; 3], color: [f32; 3]) -> Vec<Triangle> {
    let mut tris = vec![];
    push_box(
        &mut tris,
        &Isometry3::translation(center[0], center[1], center[2]),
        &Vector3::from(half),
        color,
    );
    tris
}

#[test]
fn a_rendered_box_fills_its_projected_silhouette_with_the_right_depth() {
    let cam = Camera::static_camera();
    let (c, half) = ([0.05, -0.12, 0.46], [0.028, 0.02, 0.02]);
    let tris = block_scene(c, half, [1.0, 0.0, 0.0]);
    let mut img = RgbdImage::for_camera(&cam);
    render(&cam, &tris, &Lighting::default(), &mut img);
    let (mut umin, mut umax, mut vmin, mut vmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                let p = Point3::new(c[0] + sx * half[0], c[1] + sy * half[1], c[2] + sz * half[2]);
                let (u, v, _) = cam.project(&p).unwrap();
                (umin, umax, vmin, vmax) = (umin.min(u), umax.max(u), vmin.min(v), vmax.max(v));
            }
        }
    }
    let drawn: Vec<(usize, usize)> = (0..200)
        .flat_map(|v| (0..200).map(move |u| (u, v)))
        .filter(|&(u, v)| img.depth_at(u, v) < 9.0)
        .collect();
    let du: Vec<f64> = drawn.iter().map(|&(u, _)| u as f64 + 0.5).collect();
    let dv: Vec<f64> = drawn.iter().map(|&(_, v)| v as f64 + 0.5).collect();
    let fmin = |x: &[f64]| x.iter().cloned().fold(f64::MAX, f64::min);
    let fmax = |x: &[f64]| x.iter().cloned().fold(f64::MIN, f64::max);
    // Drawn pixel centres lie inside the projected box and reach to within 1.5 px of its extremes
    // (the extremes are corners, where the silhouette narrows to a point).
    for (lo, hi, d) in [(umin, umax, &du), (vmin, vmax, &dv)] {
        assert!(fmin(d) >= lo && fmax(d) <= hi, "{lo}..{hi} vs {}..{}", fmin(d), fmax(d));
        assert!(fmin(d) - lo < 1.5 && hi - fmax(d) < 1.5, "{lo}..{hi} vs {}..{}", fmin(d), fmax(d));
    }
    for &(u, v) in &drawn {
        let [r, g, b] = img.pixel(u, v);
        assert!(r > 100 && g == 0 && b == 0, "the block is red: {r},{g},{b}");
    }
    // Depth at a pixel on the top face = eye-space z of where that pixel's ray meets z = 0.48.
    let (u, v, _) = cam.project(&Point3::new(c[0], c[1], c[2] + half[2])).unwrap();
    let (pu, pv) = (u.floor() + 0.5, v.floor() + 0.5);
    let view_inv = cam.view().inverse();
    let f = cam.focal_px();
    let ray = view_inv.rotation * Vector3::new((pu - 100.0) / f, -(pv - 100.0) / f, -1.0);
    let t = (0.48 - cam.eye.z) / ray.z;
    let want = t; // the eye-space ray has z = -1, so its parameter is the eye-space depth
    let got = img.depth_at(u.floor() as usize, v.floor() as usize) as f64;
    assert!((got - want).abs() < 1e-5, "{got} vs {want}");
}

#[test]
fn background_reads_far_and_the_nearer_box_wins() {
    let cam = Camera::static_camera();
    let mut tris = block_scene([0.0, -0.05, 0.46], [0.03, 0.03, 0.03], [0.0, 0.0, 1.0]);
    // A red box between it and the camera.
    let toward_eye = (cam.eye - Point3::new(0.0, -0.05, 0.46)).normalize() * 0.5;
    tris.extend(block_scene(
        [toward_eye.x, -0.05 + toward_eye.y, 0.46 + toward_eye.z],
        [0.01, 0.01, 0.01],
        [1.0, 0.0, 0.0],
    ));
    let mut img = RgbdImage::for_camera(&cam);
    render(&cam, &tris, &Lighting::default(), &mut img);
    let (u, v, _) = cam.project(&Point3::new(0.0, -0.05, 0.46)).unwrap();
    let [r, _, b] = img.pixel(u as usize, v as usize);
    assert!(r > 0 && b == 0, "the red box occludes the blue one");
    assert_eq!(img.depth_at(0, 0), 10.0);
    assert_eq!(img.pixel(0, 0), Lighting::default().background);
}

#[test]
fn geometry_through_the_near_plane_is_clipped_not_dropped() {
    // The gripper camera at q0 looking at a big ground slab that extends behind it.
    let hand = Panda::default().frames(&q0()).hand;
    let cam = Camera::gripper_camera(&hand);
    let mut tris = vec![];
    push_box(
        &mut tris,
        &Isometry3::translation(0.0, 0.0, 0.0),
        &Vector3::new(3.0, 3.0, 0.44),
        [0.5, 0.4, 0.3],
    );
    let mut img = RgbdImage::for_camera(&cam);
    render(&cam, &tris, &Lighting::default(), &mut img);
    // The slab's top at z = 0.44 fills the view; the depth at the centre is the axis' hit.
    assert!(img.depth.iter().all(|&d| d < 2.0), "every pixel sees the slab");
    let fwd = (cam.target - cam.eye).normalize();
    let axis_hit = (0.44 - cam.eye.z) / fwd.z;
    let centre = (img.depth_at(41, 41) + img.depth_at(42, 42)) as f64 / 2.0;
    assert!((centre - axis_hit).abs() < 0.01, "{centre} vs {axis_hit}");
    // A triangle wholly behind the camera draws nothing.
    let behind = cam.eye - fwd * 0.5;
    let tri = Triangle {
        v: [behind, behind + Vector3::new(0.1, 0.0, 0.0), behind + Vector3::new(0.0, 0.1, 0.0)],
        color: [1.0, 1.0, 1.0],
    };
    let mut img2 = RgbdImage::for_camera(&cam);
    render(&cam, &[tri], &Lighting::default(), &mut img2);
    assert!(img2.depth.iter().all(|&d| d == 2.0));
}

#[test]
fn shared_edges_draw_each_pixel_once_and_leave_no_gaps() {
    // A square face-on to the camera split into two triangles: every pixel inside is drawn.
    let cam = Camera {
        eye: Point3::new(0.0, 0.0, 1.0),
        target: Point3::origin(),
        up: Vector3::y(),
        fov_y_deg: 90.0,
        near: 0.01,
        far: 10.0,
        width: 64,
        height: 64,
    };
    let p = |x: f64, y: f64| Point3::new(x, y, 0.0);
    let tris = [
        Triangle { v: [p(-0.5, -0.5), p(0.5, -0.5), p(0.5, 0.5)], color: [1.0, 1.0, 1.0] },
        Triangle { v: [p(-0.5, -0.5), p(0.5, 0.5), p(-0.5, 0.5)], color: [1.0, 1.0, 1.0] },
    ];
    let mut img = RgbdImage::for_camera(&cam);
    render(&cam, &tris, &Lighting::default(), &mut img);
    // The square spans pixels 16..48 in both axes (focal 32 px at depth 1).
    let drawn = img.depth.iter().filter(|&&d| d < 10.0).count();
    assert_eq!(drawn, 32 * 32);
}
