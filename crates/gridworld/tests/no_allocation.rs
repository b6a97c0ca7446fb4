//! The hot path (step, observation, frames once tiles are cached) must not touch the heap.

use gridworld::{Action, Color, DoorState, EnvConfig, Grid, GridEnv, ObjectType, WorldObj};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Allocations made by this thread: the test harness allocates on its own threads meanwhile.
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

/// Allocations so far on the calling thread.
fn allocs() -> usize {
    ALLOCS.with(Cell::get)
}

// SAFETY: forwards every call to the system allocator unchanged; only counts allocations.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|n| n.set(n.get() + 1));
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn world() -> GridEnv {
    let mut g = Grid::new(8, 8).unwrap();
    g.wall_rect(0, 0, 8, 8);
    g.place(3, 3, WorldObj::new(ObjectType::Key, Color::Yellow));
    g.place(5, 2, WorldObj::door(Color::Yellow, DoorState::Locked));
    let b = g.add_object(WorldObj::new(ObjectType::Ball, Color::Red));
    let mut bx = WorldObj::new(ObjectType::Box, Color::Green);
    bx.contains = Some(b);
    g.place(2, 5, bx);
    g.place(6, 6, WorldObj::new(ObjectType::Goal, Color::Green));
    GridEnv::new(g, (1, 1), 0, None, EnvConfig { max_steps: 10_000, ..Default::default() }, "m").unwrap()
}

#[test]
fn step_observe_and_render_do_not_allocate() {
    let mut obs = vec![0u8; 7 * 7 * 3];
    let mut frame = vec![0u8; 8 * 28 * 8 * 28 * 3];
    let mut pov = vec![0u8; 7 * 8 * 7 * 8 * 3];
    let actions: Vec<Action> = (0..5000).map(|i| Action::ALL[(i * 7 + i / 3) % 7]).collect();
    // A first pass fills the tile caches with every tile this rollout shows.
    let mut warm = world();
    for &a in &actions {
        warm.step(a).unwrap();
        warm.render_into(28, true, &mut frame);
        warm.render_agent_view_into(8, &mut pov);
    }
    let mut env = world_with_caches_of(warm);
    // A grid swapped in through the public field gets its view margin on first use.
    env.observe_into(&mut obs);
    let before = allocs();
    for &a in &actions {
        env.step(a).unwrap();
        env.observe_into(&mut obs);
        env.render_into(28, true, &mut frame);
        env.render_agent_view_into(8, &mut pov);
    }
    assert_eq!(allocs() - before, 0, "the hot path allocated");
}

/// Reset `warmed`'s world to the initial state while keeping its renderer caches.
fn world_with_caches_of(mut warmed: GridEnv) -> GridEnv {
    let fresh = world();
    warmed.grid = fresh.grid.clone();
    warmed.set_agent(fresh.agent_pos(), fresh.agent_dir()).unwrap();
    warmed.set_carrying(None).unwrap();
    warmed.step_count = 0;
    warmed
}

#[test]
fn the_bot_allocates_nothing_per_step_once_warm() {
    use gridworld::babyai::levels::level_config;
    use gridworld::babyai::{BabyAiEnv, LevelOptions};
    for id in
        ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-GoTo-v0", "BabyAI-BossLevelNoUnlock-v0"]
    {
        let mut env = BabyAiEnv::new(level_config(id).unwrap(), LevelOptions::default()).unwrap();
        let episode = |env: &mut BabyAiEnv, seed: u32| -> usize {
            env.reset(Some(&[seed]), None).unwrap();
            let before = allocs();
            loop {
                let a = env.bot_action().unwrap();
                let out = env.step(a).unwrap();
                if out.terminated || out.truncated {
                    break;
                }
            }
            allocs() - before
        };
        for seed in 0..200 {
            episode(&mut env, seed);
        }
        let allocs: usize = (200..400).map(|seed| episode(&mut env, seed)).sum();
        assert_eq!(allocs, 0, "{id}: bot_action + step allocated");
    }
}
