//! Fuzz targets: each takes arbitrary bytes, feeds them to a reader or option parser that user
//! input reaches, and must return (an `Err` inside is fine) without panicking, hanging or
//! allocating without bound.
//!
//! [`TARGETS`] lists them by name. AFL++ runs them from `crates/fuzz/afl` (see
//! `docs/reliability.md`); `tests/corpora.rs` replays each one's corpus under `corpus/<name>/` and a
//! few thousand mutations of it, which is the smoke pass CI runs.

#![warn(missing_docs)]

use gridworld::babyai::confound::{Confound, Decorrelation};
use gridworld::babyai::levels::{level_config, level_ids};
use gridworld::babyai::{BabyAiEnv, LevelOptions};
use gridworld::{Color, ObjectType};
use rollout::shard::chunk::{message_on, record, ChunkBuffer};
use rollout::{Dataset, GenConfig, Manifest, Shard};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// A fuzz target: bytes in, nothing out; a panic is a finding.
pub type Target = fn(&[u8]);

/// Every target by name (the name of its corpus folder and of its AFL binary).
pub const TARGETS: [(&str, Target); 7] = [
    ("shard", shard),
    ("chunk", chunk),
    ("manifest", manifest),
    ("gen_config", gen_config),
    ("gen_args", gen_args),
    ("level_options", level_options),
    ("reset_to_state", reset_to_state),
];

/// The target called `name`.
pub fn target(name: &str) -> Option<Target> {
    TARGETS.iter().find(|(n, _)| *n == name).map(|(_, t)| *t)
}

/// A scratch folder of this process for `what`.
fn scratch(what: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("nlgoals-fuzz-{}-{what}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch folder");
    dir
}

/// Remove this process's scratch folders (the targets' temporary files and small dataset).
pub fn remove_scratch() {
    let prefix = format!("nlgoals-fuzz-{}-", std::process::id());
    let Ok(entries) = std::fs::read_dir(std::env::temp_dir()) else { return };
    for e in entries.flatten() {
        if e.file_name().to_string_lossy().starts_with(&prefix) {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}

/// A shard file (`data`), opened and read through: metadata, every episode, every image stream.
pub fn shard(data: &[u8]) {
    let path = scratch("shard").join("input.mcap");
    std::fs::write(&path, data).expect("scratch file");
    read_shard(&path);
}

fn read_shard(path: &Path) {
    let Ok(shard) = Shard::open(path) else { return };
    let mut buf = ChunkBuffer::default();
    let topics: Vec<String> = shard.meta().image_topics.clone();
    for k in 0..shard.len().min(64) {
        let _ = shard.episode_with(k, &mut buf);
        let _ = shard.record_with::<rollout::TabletopRecord>(k, &mut buf);
        for t in topics.iter().chain(std::iter::once(&"/frames".to_string())) {
            let _ = shard.images(k, t, &mut buf);
            let _ = shard.images_range(k, t, 1..3, &mut buf);
        }
    }
}

/// A chunk record (`data` as a whole file, the chunk at offset 0), decompressed, its records walked.
pub fn chunk(data: &[u8]) {
    let mut buf = ChunkBuffer::default();
    let Ok(mut records) = buf.decompress(data, 0) else { return };
    let _ = message_on(records, 1);
    while !records.is_empty() {
        match record(records) {
            Ok((_, _, after)) => records = after,
            Err(_) => return,
        }
    }
}

/// Two real shards (4 + 2 BabyAI episodes), generated once per process, and their manifest.
fn small_dataset() -> &'static (PathBuf, String) {
    static DATASET: OnceLock<(PathBuf, String)> = OnceLock::new();
    DATASET.get_or_init(|| {
        let dir = scratch("dataset").join("ds");
        let _ = std::fs::remove_dir_all(&dir);
        let argv = ["--levels", "BabyAI-GoToLocal-v0", "--episodes", "4", "--val-episodes", "2", "--quiet"];
        let argv = std::iter::once("gen-dataset")
            .chain(argv)
            .map(String::from)
            .chain(["--out".into(), dir.display().to_string()]);
        let args = rollout::cli::parse_generate_args(argv).expect("fixed flags");
        rollout::cli::generate(&args).expect("a small dataset");
        let manifest = std::fs::read_to_string(dir.join("manifest.json")).expect("written");
        (dir, manifest)
    })
}

/// A `manifest.json` (`data`) beside two real shards: parsed, then the dataset opened (which
/// checks every figure against the shards) and read.
pub fn manifest(data: &[u8]) {
    let (dir, _) = small_dataset();
    let _ = serde_json::from_slice::<Manifest>(data);
    std::fs::write(dir.join("manifest.json"), data).expect("scratch manifest");
    if let Ok(ds) = Dataset::open(dir) {
        for g in 0..ds.len().min(8) {
            let _ = ds.episode(g);
        }
    }
}

/// The seed manifest of [`manifest`]'s corpus (a real one).
pub fn manifest_seed() -> Vec<u8> {
    small_dataset().1.clone().into_bytes()
}

/// A stored generator configuration (`data`, JSON in either layout): parsed, validated, planned
/// and split into shards.
pub fn gen_config(data: &[u8]) {
    let Ok(value) = serde_json::from_slice::<serde_json::Value>(data) else { return };
    let Ok(config) = GenConfig::from_stored(value) else { return };
    if config.validate().is_ok() {
        let _ = config.plan();
        let specs = config.shards();
        assert!(specs.len() <= (config.train_shards + config.val_shards) as usize);
        let _ = config.to_json();
    }
}

/// `gen-dataset` flags (`data`, NUL-separated): parsed into a configuration and run options,
/// validated; nothing is generated.
pub fn gen_args(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let argv = std::iter::once("gen-dataset".to_string()).chain(text.split('\0').map(String::from));
    let Ok(args) = rollout::cli::parse_generate_args(argv) else { return };
    if let Ok(config) = args.config() {
        let _ = config.validate();
        let _ = args.run_options();
    }
}

/// Bytes as a little reader of level options.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        let (&b, rest) = self.0.split_first().unwrap_or((&0, &[]));
        self.0 = rest;
        b
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes([self.u8(), self.u8()])
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(std::array::from_fn(|_| self.u8()))
    }
}

/// A BabyAI level (`data` picks the level, the confound pairs, the decorrelation procedure, the
/// view size, the step limit, the seed and some actions): built, reset, stepped, the bot asked.
pub fn level_options(data: &[u8]) {
    let mut b = Bytes(data);
    let ids = level_ids();
    let id = ids[b.u16() as usize % ids.len()];
    let n = b.u8() % 5;
    let pairs: Vec<(ObjectType, Color)> = (0..n)
        .filter_map(|_| Some((ObjectType::from_index(b.u8() % 12)?, Color::from_index(b.u8() % 7)?)))
        .collect();
    let flags = b.u8();
    let Ok(confound) = Confound::new(pairs, flags & 1 != 0) else { return };
    let confound = confound.with_decorrelation(Decorrelation::ALL[(flags as usize >> 1) % 2]);
    let options = LevelOptions {
        max_steps: if flags & 4 != 0 { Some(b.u16() as u32) } else { None },
        agent_view_size: b.u8() as usize % 16,
        done_actions: flags & 8 != 0,
        confound,
    };
    let Ok(mut env) = BabyAiEnv::new(level_config(id).expect("listed level"), options) else { return };
    let seed = [b.u8() as u32];
    if env.reset(Some(&seed), None).is_err() {
        return;
    }
    // Random actions (7 is not one: then the bot's advice is taken), so the bot replans from
    // states its own play would not reach.
    for _ in 0..16 {
        let a = match gridworld::Action::from_index(b.u8() as i64 % 8) {
            Some(a) => a,
            None => match env.bot_action() {
                Ok(a) => a,
                Err(_) => continue,
            },
        };
        if env.step(a).is_err() {
            return;
        }
    }
}

/// A tabletop state (`data` as 15 robot and 24 scene f64s, then relative and absolute actions):
/// reset to it, then stepped.
pub fn reset_to_state(data: &[u8]) {
    let mut b = Bytes(data);
    let robot: Vec<f64> = (0..15).map(|_| b.f64()).collect();
    let scene: Vec<f64> = (0..24).map(|_| b.f64()).collect();
    let mut env = tabletop::TabletopEnv::new();
    if env.reset_to_state(&robot, &scene).is_err() {
        return;
    }
    for k in 0..4 {
        let a: [f64; 7] = std::array::from_fn(|_| b.f64());
        let action = if k % 2 == 0 { tabletop::Action::Relative(a) } else { tabletop::Action::Absolute(a) };
        let _ = env.step(&action);
    }
}
