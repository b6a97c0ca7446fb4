//! Steps a room with random actions and observes after each step; a target for profilers.

use gridworld::{Action, Color, EnvConfig, Grid, GridEnv, ObjectType, WorldObj};
use nprandom::NpRandom;

fn main() {
    let n = 8;
    let mut g = Grid::new(n, n).unwrap();
    g.wall_rect(0, 0, n, n);
    g.place(3, 3, WorldObj::new(ObjectType::Key, Color::Red));
    g.place(5, 2, WorldObj::new(ObjectType::Ball, Color::Blue));
    let cfg = EnvConfig { max_steps: u32::MAX, ..Default::default() };
    let mut env = GridEnv::new(g, (1, 1), 0, None, cfg, "").unwrap();
    let mut rng = NpRandom::from_seed(0);
    let acts: Vec<Action> = (0..4096).map(|_| Action::ALL[rng.rand_index(6)]).collect();
    let steps: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(10_000_000);
    let mut obs = [0u8; 147];
    let mut sum = 0u64;
    let t = std::time::Instant::now();
    for i in 0..steps {
        env.step(acts[i % acts.len()]).unwrap();
        env.observe_into(&mut obs);
        sum += obs[10] as u64;
    }
    let dt = t.elapsed().as_secs_f64();
    println!("{steps} steps in {dt:.3} s: {:.0} ns/step ({sum})", dt * 1e9 / steps as f64);
}
