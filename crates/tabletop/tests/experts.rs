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
