//! Tabletop step rates: physics only (one 30 Hz control step = 8 substeps at 240 Hz, with IK) and
//! with both cameras rendered on the CPU. `cargo bench -p tabletop`.

use criterion::{criterion_group, criterion_main, Criterion};
use tabletop::env::{Action, TabletopEnv};
use tabletop::render::RgbdImage;

fn step_rates(c: &mut Criterion) {
    let mut env = TabletopEnv::new();
    env.reset(0).unwrap();
    // A slow circle, so the IK and the contacts do real work every step.
    let mut k = 0u32;
    let mut action = move || {
        k += 1;
        let t = k as f64 * 0.1;
        Action::Relative([0.3 * t.cos(), 0.3 * t.sin(), 0.0, 0.0, 0.0, 0.0, 1.0])
    };
    c.bench_function("tabletop step (physics + IK)", |b| b.iter(|| env.step(&action()).unwrap()));
    let (mut tris, mut stat, mut grip) = (Vec::new(), RgbdImage::new(200, 200), RgbdImage::new(84, 84));
    c.bench_function("tabletop step + both cameras", |b| {
        b.iter(|| {
            env.step(&action()).unwrap();
            env.world().render_cameras(&mut tris, &mut stat, &mut grip);
        })
    });
}

criterion_group!(benches, step_rates);
criterion_main!(benches);
