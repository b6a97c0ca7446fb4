//! Play episodes: deterministic per seed, valid actions, attempts that cover the episode and
//! mostly succeed.

use tabletop::play::{generate_play, PlayConfig};

#[test]
fn play_is_deterministic_valid_and_mostly_successful() {
    let config = PlayConfig { steps: 400, ..PlayConfig::default() };
    let a = generate_play(7, &config).unwrap();
    let b = generate_play(7, &config).unwrap();
    assert_eq!(a, b, "same seed, same episode");
    assert_ne!(generate_play(8, &config).unwrap().actions, a.actions);
    assert_eq!(a.actions.len(), 400);
    assert_eq!(a.observations.len(), 401);
    assert!(a.actions.iter().all(|act| act.iter().all(|v| (-1.0..=1.0).contains(v))));
    // The attempts tile the episode in order.
    let mut at = 0;
    for s in &a.segments {
        assert_eq!(s.start, at);
        assert!(s.end > s.start);
        at = s.end;
    }
    assert_eq!(at, 400);
    // Mostly successful, over a few episodes (one episode's five or six attempts are too few to
    // judge: one bad grasp early leaves the next experts a knocked-over scene).
    let (mut attempts, mut solved) = (0, 0);
    for seed in [7, 9, 10, 11] {
        let e = if seed == 7 { a.clone() } else { generate_play(seed, &config).unwrap() };
        attempts += e.segments.len();
        solved += e.segments.iter().filter(|s| s.solved).count();
    }
    assert!(attempts >= 16 && solved * 10 >= attempts * 6, "{solved} of {attempts}");
}

#[test]
fn annotation_labels_windows_whose_end_completes_exactly_one_task() {
    use tabletop::annotate::{annotate, AnnotateConfig};
    use tabletop::language::instructions;
    use tabletop::oracle::tasks;
    let config = PlayConfig { steps: 600, ..PlayConfig::default() };
    let eps: Vec<_> = (0..3).map(|s| generate_play(s, &config).unwrap()).collect();
    let infos: Vec<&[_]> = eps.iter().map(|e| e.infos.as_slice()).collect();
    let ann_config = AnnotateConfig { quota_fraction: 0.5, ..AnnotateConfig::default() };
    let labels = annotate(&infos, &ann_config, 42);
    assert!(!labels.is_empty(), "some windows are labelled");
    for (e, a) in &labels {
        let len = a.end - a.start;
        assert!(len == 64 || (33..=48).contains(&len), "window length {len}");
        // The labelled task is done between the window's start and its end.
        assert!(tasks(&infos[*e][a.start], &infos[*e][a.end]).contains(a.task), "{a:?}");
        assert!(instructions(a.task).contains(&a.instruction));
    }
    assert_eq!(labels, annotate(&infos, &ann_config, 42), "deterministic");
    // The quota caps each task's labels.
    let tight = annotate(&infos, &AnnotateConfig { quota_fraction: 0.0, ..ann_config }, 42);
    let mut per_task = std::collections::HashMap::new();
    for (_, a) in &tight {
        *per_task.entry(a.task).or_insert(0) += 1;
    }
    assert!(per_task.values().all(|&n| n == 1));
}

#[test]
fn play_from_calvin_evaluation_like_starts_runs_and_mostly_succeeds() {
    use tabletop::eval_starts::{SLIDER_LEFT_SPOT, SLIDER_RIGHT_SPOT, TABLE_SPOTS};
    let spots = [TABLE_SPOTS[0], TABLE_SPOTS[1], SLIDER_LEFT_SPOT, SLIDER_RIGHT_SPOT];
    let at_spot = |o: &[f64]| spots.iter().any(|p| (0..2).all(|i| (o[i] - p[i]).abs() < 2e-3));
    let config = PlayConfig { steps: 400, eval_start: 1.0, ..PlayConfig::default() };
    let (mut attempts, mut solved) = (0, 0);
    for seed in [3, 11] {
        let a = generate_play(seed, &config).unwrap();
        assert_eq!(a, generate_play(seed, &config).unwrap(), "deterministic");
        assert_eq!(a.actions.len(), 400);
        // Every block starts on one of CALVIN's spots, upright, yawed π/2 ± π/8.
        let s = &a.observations[0].scene_obs;
        for k in [6, 12, 18] {
            assert!(at_spot(&s[k..k + 2]), "seed {seed}: {:?}", &s[k..k + 6]);
            assert!((s[k + 5] - std::f64::consts::FRAC_PI_2).abs() <= std::f64::consts::PI / 8.0 + 0.01);
        }
        let either = |v: f64, a: f64, b: f64| (v - a).abs() < 1e-3 || (v - b).abs() < 1e-3;
        assert!(either(s[0], 0.0, 0.28) && either(s[1], 0.0, 0.22), "door, drawer {:?}", &s[..2]);
        attempts += a.segments.len();
        solved += a.segments.iter().filter(|s| s.solved).count();
    }
    assert!(attempts >= 8 && solved * 10 >= attempts * 6, "{solved} of {attempts}");
    // With probability 0 no episode starts there, and an episode that draws the sampled reset is
    // the same whatever the probability.
    let sampled = PlayConfig { steps: 0, eval_start: 0.0, ..PlayConfig::default() };
    let half = PlayConfig { steps: 0, ..PlayConfig::default() };
    let (mut same, mut eval) = (0, 0);
    for seed in 0..40 {
        let (a, b) = (generate_play(seed, &sampled).unwrap(), generate_play(seed, &half).unwrap());
        if a == b {
            same += 1;
        } else {
            eval += 1;
            assert!([6, 12, 18].iter().all(|&k| at_spot(&b.observations[0].scene_obs[k..k + 2])));
        }
    }
    assert!(same >= 10 && eval >= 10, "{same} sampled, {eval} evaluation-like starts of 40");
}
