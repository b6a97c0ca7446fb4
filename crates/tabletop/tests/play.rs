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
