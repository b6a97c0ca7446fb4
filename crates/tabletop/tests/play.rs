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
    let solved = a.segments.iter().filter(|s| s.solved).count();
    assert!(a.segments.len() >= 4 && solved * 10 >= a.segments.len() * 6, "{solved} of {}", a.segments.len());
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
