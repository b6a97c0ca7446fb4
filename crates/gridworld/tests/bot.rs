//! The bot on every level: it always ends, succeeds where Minigrid's does, gives up instead of
//! hanging, is deterministic for any number of threads, and fixed mode solves what faithful cannot.
//! (Step-for-step identity with Minigrid's bot is checked from Python: tests/test_bot.py.)

use gridworld::babyai::bot::{BotError, BotMode};
use gridworld::babyai::levels::{all_levels, level_config};
use gridworld::babyai::vec_env::VecEnv;
use gridworld::babyai::{BabyAiEnv, LevelOptions, Solution};

fn level(id: &str, mode: BotMode) -> BabyAiEnv {
    let mut env = BabyAiEnv::new(level_config(id).expect("known level"), LevelOptions::default()).unwrap();
    env.set_bot_mode(mode);
    env
}

fn solve(env: &mut BabyAiEnv, seed: u32) -> Solution {
    env.reset(Some(&[seed]), None).unwrap();
    env.solve().unwrap()
}

/// Levels where Minigrid's bot fails on some seeds (docs/bot.md).
const IMPERFECT: [&str; 11] = [
    "BabyAI-GoToImpUnlock-v0",
    "BabyAI-Unlock-v0",
    "BabyAI-UnlockToUnlock-v0",
    "BabyAI-KeyInBox-v0",
    "BabyAI-PutNextS5N2Carrying-v0",
    "BabyAI-PutNextS6N3Carrying-v0",
    "BabyAI-PutNextS7N4Carrying-v0",
    "BabyAI-OpenDoorsOrderN2Debug-v0",
    "BabyAI-OpenDoorsOrderN4Debug-v0",
    "BabyAI-PickupDistDebug-v0",
    "BabyAI-SynthS5R2-v0",
];

#[test]
fn the_bot_ends_every_episode_of_every_level_and_solves_the_sound_ones() {
    for config in all_levels() {
        let id = config.id;
        for mode in [BotMode::Faithful, BotMode::Fixed] {
            let mut env = level(id, mode);
            let mut wins = 0;
            for seed in 0..40 {
                let s = solve(&mut env, seed);
                assert!(s.actions.len() <= env.env.config().max_steps as usize, "{id} seed {seed}");
                assert_eq!(s.actions.len(), s.rewards.len());
                assert!(s.error.is_some() || s.terminated || s.truncated, "{id} seed {seed}: {s:?}");
                wins += s.success() as u32;
            }
            if !IMPERFECT.contains(&id) {
                assert_eq!(wins, 40, "{id} ({mode:?}): the bot failed some seeds");
            }
        }
    }
}

#[test]
fn where_minigrids_bot_hangs_ours_returns_replan_limit() {
    let mut env = level("BabyAI-UnlockToUnlock-v0", BotMode::Faithful);
    let errors: Vec<_> = (0..20).filter_map(|seed| solve(&mut env, seed).error).collect();
    assert!(!errors.is_empty());
    assert!(errors.iter().all(|e| matches!(e, BotError::ReplanLimit { .. })), "{errors:?}");
}

#[test]
fn fixed_mode_solves_the_levels_minigrids_bot_cannot() {
    for id in [
        "BabyAI-PutNextS5N2Carrying-v0",
        "BabyAI-PutNextS6N3Carrying-v0",
        "BabyAI-PutNextS7N4Carrying-v0",
        "BabyAI-KeyInBox-v0",
        "BabyAI-UnlockToUnlock-v0",
    ] {
        let (mut faithful, mut fixed) = (level(id, BotMode::Faithful), level(id, BotMode::Fixed));
        let (mut before, mut after) = (0, 0);
        for seed in 0..200 {
            before += solve(&mut faithful, seed).success() as u32;
            let s = solve(&mut fixed, seed);
            assert!(s.success(), "{id} seed {seed}: {s:?}");
            after += 1;
        }
        assert!(before < after, "{id}: {before} vs {after}");
    }
}

#[test]
fn fixed_mode_changes_nothing_where_faithful_succeeds_in_one_room() {
    for id in ["BabyAI-GoToLocal-v0", "BabyAI-PutNextLocal-v0", "BabyAI-PickupLoc-v0"] {
        let (mut faithful, mut fixed) = (level(id, BotMode::Faithful), level(id, BotMode::Fixed));
        for seed in 0..300 {
            assert_eq!(solve(&mut faithful, seed), solve(&mut fixed, seed), "{id} seed {seed}");
        }
    }
}

#[test]
fn keys_locked_in_an_unreachable_room_fail_cleanly_in_fixed_mode() {
    let mut env = level("BabyAI-GoToImpUnlock-v0", BotMode::Fixed);
    let errors: Vec<_> = (0..100).filter_map(|seed| solve(&mut env, seed).error).collect();
    assert!(!errors.is_empty(), "expected the seeds whose only key is behind its own door");
    assert!(errors.iter().all(|e| *e == BotError::NothingToExplore), "{errors:?}");
}

/// Every env's bot actions over `steps` steps of a bot-driven VecEnv.
fn bot_driven_rollout(threads: usize, steps: usize) -> Vec<i64> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        let config = level_config("BabyAI-GoToObjMazeS5-v0").unwrap();
        let n = 48;
        let mut vec = VecEnv::new(config, LevelOptions::default(), n, Some(7)).unwrap();
        let (mut obs, mut fin) = (vec![0u8; n * 147], vec![0u8; n * 147]);
        let (mut dirs, mut rew, mut te, mut tr) = (vec![0; n], vec![0.0; n], vec![false; n], vec![false; n]);
        let mut actions = vec![0i64; n];
        let mut all = Vec::new();
        for _ in 0..steps {
            vec.bot_actions(&mut actions);
            all.extend_from_slice(&actions);
            let stepped: Vec<i64> = actions.iter().map(|&a| if a < 0 { 6 } else { a }).collect();
            let bufs = gridworld::babyai::vec_env::StepBuffers {
                obs: &mut obs,
                directions: &mut dirs,
                rewards: &mut rew,
                terminated: &mut te,
                truncated: &mut tr,
                final_obs: &mut fin,
            };
            vec.step(&stepped, bufs).unwrap();
        }
        all
    })
}

#[test]
fn bot_actions_are_the_same_for_any_number_of_threads() {
    let one = bot_driven_rollout(1, 300);
    assert!(one.iter().all(|&a| (0..=6).contains(&a)));
    assert_eq!(one, bot_driven_rollout(2, 300));
    assert_eq!(one, bot_driven_rollout(3, 300));
}
