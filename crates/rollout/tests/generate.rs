//! Generation is deterministic for any number of workers, episodes round-trip through their byte
//! encoding, and damaged records give errors that say where.

use gridworld::babyai::LevelOptions;
use rollout::{generate, BabyAiSource, DatasetPlan, Episode, EpisodeSource, Preset, Split, BABYAI_SMALL};

fn small_source() -> BabyAiSource {
    BABYAI_SMALL.source().unwrap()
}

#[test]
fn presets_are_the_thesis_datasets() {
    assert_eq!(Preset::named("babyai-small"), Some(BABYAI_SMALL));
    assert_eq!(BABYAI_SMALL.levels.len(), 6);
    assert_eq!(Preset::named("babyai-play").unwrap().levels.len(), 13);
    assert!(Preset::named("babyai-large").is_none());
    let play = Preset::named("babyai-play").unwrap().source().unwrap();
    assert_eq!(play.tasks().len(), 13);
}

fn bytes_with_threads(threads: usize, source: &BabyAiSource, plan: &DatasetPlan) -> Vec<u8> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let eps = pool.install(|| generate(source, plan, Split::Train, 0..300, 10)).unwrap();
    eps.iter().flat_map(Episode::to_bytes).collect()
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
    let eps = generate(&source, &plan, Split::Val, 0..200, 10).unwrap();
    let mut per_task = [0; 6];
    for ep in &eps {
        assert!(ep.success && !ep.is_empty());
        assert_eq!(ep.states.len(), ep.len() + 1);
        assert_eq!(ep.rewards.len(), ep.len());
        assert!(*ep.rewards.last().unwrap() > 0.0);
        assert_eq!(ep.mission.split(' ').take(3).collect::<Vec<_>>(), ["go", "to", "the"]);
        per_task[ep.task as usize] += 1;
        assert_eq!(Episode::from_bytes(&ep.to_bytes()).unwrap(), *ep);
    }
    assert!(per_task.iter().all(|&n| n > 15), "tasks drawn unevenly: {per_task:?}");
}

#[test]
fn weights_choose_tasks_and_episode_i_does_not_depend_on_the_range() {
    let source = small_source();
    let plan = DatasetPlan::new(3, vec![0.0, 0.0, 1.0, 0.0, 0.0, 3.0]).unwrap();
    let all = generate(&source, &plan, Split::Train, 0..100, 10).unwrap();
    assert!(all.iter().all(|e| e.task == 2 || e.task == 5));
    let fives = all.iter().filter(|e| e.task == 5).count();
    assert!((60..=90).contains(&fives), "{fives}");
    let tail = generate(&source, &plan, Split::Train, 60..100, 10).unwrap();
    assert_eq!(all[60..], tail[..]);
    assert!(DatasetPlan::new(0, vec![]).is_err());
    assert!(DatasetPlan::new(0, vec![0.0, 0.0]).is_err());
    assert!(DatasetPlan::new(0, vec![1.0, f64::NAN]).unwrap_err().contains("task 1"));
}

#[test]
fn the_recorded_seed_replays_to_the_same_episode() {
    let mut source = small_source();
    let plan = DatasetPlan::new(11, vec![1.0; 6]).unwrap();
    for ep in generate(&source, &plan, Split::Train, 0..50, 10).unwrap() {
        let mut again = source.attempt(ep.task as usize, ep.seed).unwrap();
        again.retries = ep.retries;
        assert_eq!(again, ep);
    }
}

#[test]
fn damaged_records_are_errors_that_name_the_offset() {
    let source = small_source();
    let plan = DatasetPlan::new(0, vec![1.0; 6]).unwrap();
    let bytes = generate(&source, &plan, Split::Train, 0..1, 10).unwrap()[0].to_bytes();
    for cut in [0, 3, 10, 30, bytes.len() - 1] {
        let e = Episode::from_bytes(&bytes[..cut]).unwrap_err();
        assert!(e.contains("offset"), "{e}");
    }
    let mut bad = bytes.clone();
    bad[0] ^= 0xFF;
    assert!(Episode::from_bytes(&bad).unwrap_err().contains("bad magic"));
    let mut long = bytes.clone();
    long.push(0);
    assert!(Episode::from_bytes(&long).unwrap_err().contains("trailing"));
    assert!(BabyAiSource::new(&["BabyAI-Nope-v0"], &LevelOptions::default()).is_err());
}
