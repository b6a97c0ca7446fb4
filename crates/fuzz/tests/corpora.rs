//! The fuzz targets' smoke pass (what CI runs instead of a fuzzer): every file of each target's
//! corpus, then a few hundred deterministic mutations of each (bit flips, byte edits, cuts,
//! splices), must run without a panic. The long runs are AFL++'s (docs/reliability.md).

use fuzz_targets::{remove_scratch, target, TARGETS};
use std::path::PathBuf;

/// The corpus of `name`: every file under `corpus/<name>/`, sorted, with whether to mutate it
/// (not a `hang-*` file: a former hang now takes its full rejection budget, about a second).
fn corpus(name: &str) -> Vec<(Vec<u8>, bool)> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("corpus").join(name);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
        .iter()
        .map(|f| {
            let hang = f.file_name().is_some_and(|n| n.to_string_lossy().starts_with("hang-"));
            (std::fs::read(f).unwrap(), !hang)
        })
        .collect()
}

/// A small xorshift stream: the same mutations on every run.
struct Stream(u64);

impl Stream {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutation of `seed` (`other` is spliced in by some).
fn mutate(seed: &[u8], other: &[u8], s: &mut Stream) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..1 + s.below(4) {
        let at = s.below(v.len());
        match s.below(6) {
            0 if !v.is_empty() => v[at] ^= 1 << s.below(8),
            1 if !v.is_empty() => v[at] = [0, 0xff, 0x7f, 0x80, 1][s.below(5)],
            2 => v.truncate(at),
            3 if !v.is_empty() => {
                let n = s.below(16).min(v.len() - at);
                v.drain(at..at + n);
            }
            4 => {
                let from = s.below(other.len());
                let n = s.below(32).min(other.len() - from);
                v.splice(at..at, other[from..from + n].iter().copied());
            }
            _ if v.len() >= at + 8 => v[at..at + 8].copy_from_slice(&u64::MAX.to_le_bytes()),
            _ => v.push(s.next() as u8),
        }
    }
    v
}

/// Mutations per corpus file: fewer for the targets whose one run is slow.
fn mutations(name: &str) -> usize {
    match name {
        "level_options" | "reset_to_state" | "manifest" => 60,
        _ => 300,
    }
}

#[test]
fn every_target_has_a_corpus_and_survives_it_and_its_mutations() {
    for (name, run) in TARGETS {
        let files = corpus(name);
        assert!(!files.is_empty(), "corpus/{name} is empty");
        let mut s = Stream(0x9e37_79b9_7f4a_7c15);
        for (k, (seed, mutate_it)) in files.iter().enumerate() {
            run(seed);
            let other = &files[(k + 1) % files.len()].0;
            for _ in 0..if *mutate_it { mutations(name) } else { 0 } {
                run(&mutate(seed, other, &mut s));
            }
        }
    }
    assert!(target("shard").is_some() && target("nope").is_none());
    remove_scratch();
}
