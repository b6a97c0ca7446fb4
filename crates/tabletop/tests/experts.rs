//! Scripted experts solve their tasks, as the oracle judges, from sampled starts; preconditions
//! are refused with a reason. (Per-task rates over many starts: `examples/experts.rs`.)

use tabletop::expert::{prepare_start, run_expert, Expert, ExpertError};
use tabletop::oracle::{Place, Side};
use tabletop::scene::Block;
use tabletop::{TabletopEnv, Task};

#[test]
fn experts_solve_articulated_and_block_tasks() {
    let mut env = TabletopEnv::new();
    let tasks = [
        Task::TurnOnLed,
        Task::TurnOnLightbulb,
        Task::TurnOffLightbulb,
        Task::OpenDrawer,
        Task::CloseDrawer,
        Task::MoveSlider(Side::Left),
        Task::Lift(Block::Red, Place::Drawer),
        Task::Rotate(Block::Pink, Side::Left),
        Task::UnstackBlock,
        Task::PushIntoDrawer,
    ];
    for task in tasks {
        let mut solved = 0;
        let mut valid = 0;
        for seed in 0..4 {
            prepare_start(&mut env, task, seed).unwrap();
            match run_expert(&mut env, task, 240) {
                Ok(Some(_)) => {
                    solved += 1;
                    valid += 1;
                }
                Ok(None) => valid += 1,
                Err(ExpertError::Precondition { .. }) => {}
                Err(e) => panic!("{e}"),
            }
        }
        assert!(valid > 0, "{}: no valid start in 4 seeds", task.name());
        assert_eq!(solved, valid, "{}", task.name());
    }
}

#[test]
fn an_expert_refuses_a_start_its_task_cannot_begin_from() {
    let mut env = TabletopEnv::new();
    let obs = prepare_start(&mut env, Task::TurnOffLed, 0).unwrap();
    let err = Expert::new(Task::TurnOnLed, &obs, &env.scene_info()).unwrap_err();
    assert!(err.to_string().contains("turn_on_led: cannot start here"), "{err}");
}

/// The first tasks of CALVIN's chains from its exact start states (`tests/data/`, written by
/// `make_calvin_eval_starts.py`), run as CALVIN's evaluation runs them: solved, of `n` chains
/// taken every `stride`-th from CALVIN's order.
fn calvin_first_tasks(n: usize, stride: usize) -> usize {
    use tabletop::eval_starts::{parse_chains, parse_starts, run_first_task, Outcome};
    let starts = parse_starts(include_str!("data/calvin_eval_starts.csv")).unwrap();
    let chains = parse_chains(include_str!("data/calvin_eval_chains.csv")).unwrap();
    let mut env = TabletopEnv::new();
    let mut solved = 0;
    let mut missed = Vec::new();
    for (i, chain) in chains.iter().enumerate().step_by(stride).take(n) {
        let s = &starts[chain.start];
        match run_first_task(&mut env, &s.robot_obs, &s.scene_obs, chain.tasks[0]) {
            Outcome::Solved(_) => solved += 1,
            other => missed.push(format!("chain {i}: {} {other:?}", chain.tasks[0].name())),
        }
    }
    println!("{solved} of {n} first tasks solved; not solved: {missed:#?}");
    solved
}

#[test]
fn experts_solve_calvins_evaluation_first_tasks() {
    // Every tenth of CALVIN's 1000 chains.
    let solved = calvin_first_tasks(100, 10);
    assert!(solved >= 95, "{solved} of 100");
}

#[test]
#[ignore = "all 1000 chains: about 35 s in release; docs/tabletop.md quotes its result"]
fn experts_solve_all_1000_calvin_first_tasks() {
    let solved = calvin_first_tasks(1000, 1);
    assert!(solved >= 950, "{solved} of 1000");
}
