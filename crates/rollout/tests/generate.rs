//! Generation is deterministic for any number of workers, episodes follow the step convention and
//! round-trip through their protobuf encoding, and re-rendered states equal the env's frames.

use gridworld::babyai::LevelOptions;
use prost::Message;
use rollout::{generate, BabyAiSource, DatasetPlan, Episode, EpisodeSource, Preset, Split, BABYAI_SMALL};

fn small_source() -> BabyAiSource {
    BABYAI_SMALL.source().unwrap()
}

#[test]
fn presets_are_the_thesis_datasets() {
    assert_eq!(Preset::named("babyai-small"), Some(BABYAI_SMALL));
    assert_eq!(BABYAI_SMALL.tasks.len(), 6);
    assert_eq!(Preset::named("babyai-play").unwrap().tasks.len(), 13);
    assert!(Preset::named("babyai-large").is_none());
    let play = Preset::named("babyai-play").unwrap().source().unwrap();
    assert_eq!(play.tasks().len(), 13);
}

fn bytes_with_threads(threads: usize, source: &BabyAiSource, plan: &DatasetPlan) -> Vec<u8> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let eps = pool.install(|| generate(source, plan, Split::Train, 0..300)).unwrap();
    eps.iter().flat_map(Episode::encode_to_vec).collect()
}

#[test]
fn the_same_bytes_for_one_two_and_four_workers() {
    let source = small_source();
    let plan = DatasetPlan::new(7, vec![1.0; 6]).unwrap();
    let one = bytes_with_threads(1, &source, &plan);
    assert_eq!(one, bytes_with_threads(2, &source, &plan));
    assert_eq!(one, bytes_with_threads(4, &source, &plan));
    let other_seed = DatasetPlan::new(8, vec![1.0; 6]).unwrap();
    assert_ne!(one, bytes_with_threads(2, &source, &other_seed));
}

#[test]
fn episodes_succeed_follow_the_step_convention_and_round_trip() {
    let source = small_source();
    let plan = DatasetPlan::new(0, vec![1.0; 6]).unwrap();
    let eps = generate(&source, &plan, Split::Val, 0..200).unwrap();
    let mut per_task = [0; 6];
    for (i, ep) in eps.iter().enumerate() {
        assert!(ep.success && !ep.is_empty());
        assert_eq!((ep.index, ep.split.as_str()), (i as u64, "val"));
        assert_eq!(ep.grids.len(), (ep.len() + 1) * 8 * 8 * 3);
        assert_eq!(ep.poses.len(), (ep.len() + 1) * 3);
        assert_eq!(ep.rewards.len(), ep.len());
        assert!(*ep.rewards.last().unwrap() > 0.0);
        // The reference's post-success step: `done`, still rewarded for GoTo.
        assert_eq!(ep.post_action, Some(6));
        assert!(ep.post_reward.unwrap() > 0.0);
        assert_eq!(ep.level, BABYAI_SMALL.tasks[ep.task as usize]);
        assert_eq!(ep.mission.split(' ').take(3).collect::<Vec<_>>(), ["go", "to", "the"]);
        per_task[ep.task as usize] += 1;
        ep.validate().unwrap();
        assert_eq!(Episode::decode(&ep.encode_to_vec()[..]).unwrap(), *ep);
    }
    assert!(per_task.iter().all(|&n| n > 15), "tasks drawn unevenly: {per_task:?}");
}

#[test]
fn weights_choose_tasks_and_episode_i_does_not_depend_on_the_range() {
    let source = small_source();
    let plan = DatasetPlan::new(3, vec![0.0, 0.0, 1.0, 0.0, 0.0, 3.0]).unwrap();
    let all = generate(&source, &plan, Split::Train, 0..100).unwrap();
    assert!(all.iter().all(|e| e.task == 2 || e.task == 5));
    let fives = all.iter().filter(|e| e.task == 5).count();
    assert!((60..=90).contains(&fives), "{fives}");
    let tail = generate(&source, &plan, Split::Train, 60..100).unwrap();
    assert_eq!(all[60..], tail[..]);
    assert!(DatasetPlan::new(0, vec![]).is_err());
    assert!(DatasetPlan::new(0, vec![0.0, 0.0]).is_err());
    assert!(DatasetPlan::new(0, vec![1.0, f64::NAN]).unwrap_err().contains("task 1"));
}

#[test]
fn the_recorded_seed_replays_to_the_same_episode() {
    let mut source = small_source();
    let plan = DatasetPlan::new(11, vec![1.0; 6]).unwrap();
    for ep in generate(&source, &plan, Split::Train, 0..50).unwrap() {
        let mut again = Episode::default();
        source.attempt(ep.task as usize, ep.seed, &mut again).unwrap();
        (again.retries, again.index, again.split) = (ep.retries, ep.index, ep.split.clone());
        assert_eq!(again, ep);
    }
}

#[test]
fn paraphrases_are_seeded_per_episode_and_change_nothing_else() {
    let source = small_source();
    let plain = DatasetPlan::new(5, vec![1.0; 6]).unwrap();
    let para = DatasetPlan { paraphrase: true, ..plain.clone() };
    let a = generate(&source, &plain, Split::Train, 0..100).unwrap();
    let b = generate(&source, &para, Split::Train, 0..100).unwrap();
    let mut changed = 0;
    for (x, y) in a.iter().zip(&b) {
        assert!(x.paraphrase.is_empty() && !y.paraphrase.is_empty());
        changed += (y.paraphrase != y.mission) as usize;
        assert_eq!(Episode { paraphrase: String::new(), ..y.clone() }, *x);
    }
    assert!(changed > 70, "{changed} of 100 paraphrases differ from the mission");
    assert_eq!(b, generate(&source, &para, Split::Train, 0..100).unwrap());
}

#[test]
fn validation_names_the_bad_field_and_unknown_levels_are_errors() {
    let source = small_source();
    let plan = DatasetPlan::new(0, vec![1.0; 6]).unwrap();
    let ep = generate(&source, &plan, Split::Train, 0..1).unwrap().remove(0);
    let bad = |f: &dyn Fn(&mut Episode)| {
        let mut e = ep.clone();
        f(&mut e);
        e.validate().unwrap_err()
    };
    assert!(bad(&|e| e.length += 1).contains("field grids"));
    assert!(bad(&|e| e.actions[0] = 9).contains("field actions"));
    assert!(bad(&|e| e.poses[0] = 200).contains("field poses"));
    assert!(bad(&|e| e.split = "test".into()).contains("field split"));
    assert!(bad(&|e| e.grids[0] = 250).contains("field grids: state 0 cell (0, 0)"));
    assert!(bad(&|e| e.grids[3 * 9 + 1] = 6).contains("cell (1, 1)"));
    assert!(bad(&|e| e.carrying[0] = 2).contains("field carrying"));
    assert!(bad(&|e| e.post_action = Some(9)).contains("field post_action"));
    assert!(bad(&|e| {
        e.rewards.pop();
    })
    .contains("field rewards"));
    assert!(BabyAiSource::new(&["BabyAI-Nope-v0"], &LevelOptions::default()).is_err());
}

#[test]
fn frames_re_rendered_from_stored_states_equal_the_env_render() {
    let play = Preset::named("babyai-play").unwrap();
    let source = play.source().unwrap();
    let plan = DatasetPlan::new(2, vec![1.0; 13]).unwrap();
    let mut renderer = gridworld::Renderer::new();
    for ep in generate(&source, &plan, Split::Train, 0..40).unwrap() {
        let config = gridworld::babyai::levels::level_config(&ep.level).unwrap();
        let mut env = gridworld::babyai::BabyAiEnv::new(config, play.options()).unwrap();
        let words = [ep.seed as u32, (ep.seed >> 32) as u32];
        env.reset(Some(&words[..if ep.seed >> 32 == 0 { 1 } else { 2 }]), None).unwrap();
        for t in 0..=ep.len() {
            for tile in [4, 9] {
                let ours = rollout::babyai::render::render_state(&mut renderer, &ep, t, tile).to_vec();
                assert_eq!(ours, env.env.render(tile, false), "{} seed {} state {t}", ep.level, ep.seed);
            }
            if t < ep.len() {
                env.step(gridworld::Action::from_index(ep.actions[t] as i64).unwrap()).unwrap();
            }
        }
    }
}
