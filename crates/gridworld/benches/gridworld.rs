//! Criterion benches of the hot paths: step with observation, observation alone, full frame
//! 224x224, agent-view frame, RNG draws. Minigrid's own figures are in `bench/bench_gridworld.py`,
//! which runs both in one process and prints ratios.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use gridworld::{Action, Color, DoorState, EnvConfig, Grid, GridEnv, ObjectType, WorldObj};
use nprandom::NpRandom;
use std::hint::black_box;

/// A BabyAI-like room of side `n` (8 = one room, 22 = a 3x3 maze footprint) with scattered objects.
fn world(n: usize) -> GridEnv {
    let mut g = Grid::new(n, n).unwrap();
    g.wall_rect(0, 0, n, n);
    let mut rng = NpRandom::from_seed(1);
    let kinds = [ObjectType::Key, ObjectType::Ball, ObjectType::Box];
    for _ in 0..(n * n / 10) {
        let (x, y) = rng.rand_pos(1, n as i64 - 1, 1, n as i64 - 1);
        if g.get(x as usize, y as usize).is_none() && (x, y) != (1, 1) {
            let kind = kinds[rng.rand_index(3)];
            g.place(x as usize, y as usize, WorldObj::new(kind, Color::random(&mut rng)));
        }
    }
    if n > 8 {
        for k in 1..n - 1 {
            if k % 7 != 3 {
                g.put(7, k, WorldObj::new(ObjectType::Wall, Color::Grey));
            }
        }
        g.put(7, 3, WorldObj::door(Color::Red, DoorState::Closed));
    }
    let cfg = EnvConfig { max_steps: u32::MAX, ..Default::default() };
    GridEnv::new(g, (1, 1), 0, None, cfg, "go to the red ball").unwrap()
}

fn actions() -> Vec<Action> {
    let mut rng = NpRandom::from_seed(2);
    (0..4096).map(|_| Action::ALL[rng.rand_index(6)]).collect()
}

fn bench_step(c: &mut Criterion) {
    let acts = actions();
    let mut group = c.benchmark_group("step_with_obs");
    group.throughput(Throughput::Elements(acts.len() as u64));
    for n in [8, 22] {
        group.bench_function(format!("{n}x{n}"), |b| {
            let mut obs = [0u8; 7 * 7 * 3];
            b.iter_batched_ref(
                || world(n),
                |env| {
                    for &a in &acts {
                        black_box(env.step(a).unwrap());
                        env.observe_into(&mut obs);
                    }
                    black_box(&obs);
                },
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

fn bench_observe(c: &mut Criterion) {
    let mut env = world(8);
    let mut obs = [0u8; 7 * 7 * 3];
    c.bench_function("agent_view_encode", |b| {
        b.iter(|| {
            env.observe_into(&mut obs);
            black_box(&obs);
        })
    });
}

fn bench_render(c: &mut Criterion) {
    let mut env = world(8);
    let mut frame = vec![0u8; 224 * 224 * 3];
    env.render_into(28, true, &mut frame);
    c.bench_function("full_render_224x224", |b| {
        b.iter(|| {
            env.render_into(28, true, &mut frame);
            black_box(&frame);
        })
    });
    let acts = actions();
    let mut k = 0;
    c.bench_function("step_then_full_render_224x224", |b| {
        b.iter(|| {
            env.step(acts[k % acts.len()]).unwrap();
            k += 1;
            env.render_into(28, true, &mut frame);
            black_box(&frame);
        })
    });
    let mut pov = vec![0u8; 56 * 56 * 3];
    env.render_agent_view_into(8, &mut pov);
    c.bench_function("agent_view_render_56x56", |b| {
        b.iter(|| {
            env.render_agent_view_into(8, &mut pov);
            black_box(&pov);
        })
    });
    c.bench_function("tile_rasterise_uncached_32", |b| {
        b.iter(|| black_box(gridworld::render_tile(Some([4, 0, 1]), Some(1), true, 32)))
    });
}

fn bench_rng(c: &mut Criterion) {
    let mut rng = NpRandom::from_seed(3);
    c.bench_function("rng_integers_0_6", |b| b.iter(|| black_box(rng.integers(0, 6))));
}

fn bench_reset(c: &mut Criterion) {
    use gridworld::babyai::{levels::level_config, BabyAiEnv, LevelOptions};
    let mut group = c.benchmark_group("babyai_reset");
    for id in ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-GoTo-v0", "BabyAI-BossLevel-v0"] {
        let mut env = BabyAiEnv::new(level_config(id).unwrap(), LevelOptions::default()).unwrap();
        env.reset(Some(&[0]), None).unwrap();
        group.bench_function(id.trim_start_matches("BabyAI-").trim_end_matches("-v0"), |b| {
            b.iter(|| env.reset(None, None).unwrap())
        });
    }
    group.finish();
}

/// One demonstration: reset to the next seed, then the bot plays the episode (env steps included).
fn bench_bot(c: &mut Criterion) {
    use gridworld::babyai::{levels::level_config, BabyAiEnv, LevelOptions};
    let mut group = c.benchmark_group("bot_demo");
    for id in ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-BossLevel-v0"] {
        let mut env = BabyAiEnv::new(level_config(id).unwrap(), LevelOptions::default()).unwrap();
        let mut seed = 0u32;
        group.bench_function(id.trim_start_matches("BabyAI-").trim_end_matches("-v0"), |b| {
            b.iter(|| {
                seed = seed.wrapping_add(1);
                env.reset(Some(&[seed]), None).unwrap();
                black_box(env.solve().unwrap().actions.len())
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench_step, bench_observe, bench_render, bench_rng, bench_reset, bench_bot);
criterion_main!(benches);
