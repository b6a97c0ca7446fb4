// Scratch (not committed): TCP tracking along piecewise-straight paths with the world's IK + cap.
use nalgebra::{Isometry3, Translation3, Vector3};
use tabletop::euler::quaternion_from_euler;
use tabletop::panda::{q0, IkConfig, Panda};

fn track(path: &[Vector3<f64>], speed: f64) -> (f64, Vector3<f64>) {
    let arm = Panda::default();
    let cap = 2.0 / 30.0;
    let rot = quaternion_from_euler(&Vector3::new(3.09045, -0.02909, 1.50014));
    let mut q = q0();
    let mut worst = (0.0, Vector3::zeros());
    let mut at = arm.tcp(&q).translation.vector;
    for (i, &p) in path.iter().enumerate() {
        let n = ((p - at).norm() / if i == 0 { 0.015 } else { speed }).ceil().max(1.0) as usize;
        for k in 1..=n + 10 {
            let t = at + (p - at) * (k.min(n) as f64 / n as f64);
            let target = Isometry3::from_parts(Translation3::from(t), rot);
            let sol = arm.solve_ik(&target, &q, &IkConfig::default());
            q += (sol.q - q).map(|d| d.clamp(-cap, cap));
            let e = (arm.tcp(&q).translation.vector - t).norm();
            if i > 0 && e > worst.0 {
                worst = (e, t);
            }
        }
        at = p;
    }
    worst
}

fn main() {
    let py = 0.0924;
    let z = 0.473;
    for px in
        [-0.30, -0.28, -0.27, -0.265, -0.26, -0.25, -0.241, -0.23, -0.22, -0.215, -0.21, -0.2, -0.18, -0.16]
    {
        let v = |x: f64, y: f64| Vector3::new(x, y, z);
        let (e0, _) = track(&[v(px, -0.07), v(px, py)], 0.005);
        print!("px {px:+.3}: direct {:>4.1} |", e0 * 1000.0);
        for off in [0.04, 0.045, 0.05] {
            for yin in [0.02, 0.025, 0.03] {
                let path = [v(px + off, -0.07), v(px + off, yin), v(px, yin), v(px, py), v(px, py - 0.03)];
                let (e, _) = track(&path, 0.005);
                print!(" {:>4.1}", e * 1000.0);
            }
        }
        println!();
    }
}
