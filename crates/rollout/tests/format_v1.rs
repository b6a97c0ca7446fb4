//! Datasets of stored format 1 (generated before the configuration held its world under `world`,
//! by the generator at commit 65c06e9) still open, verify and decode, and their configurations
//! read as today's.

use rollout::config::World;
use rollout::shard::ChunkBuffer;
use rollout::{Dataset, GenConfig, TabletopRecord};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/format-v1").join(name)
}

/// The fixture `name`, opened and verified; its manifest's configuration is its `config.json`'s.
fn open_fixture(name: &str) -> Dataset {
    let dir = fixture(name);
    let ds = Dataset::open(&dir).unwrap();
    ds.verify().unwrap();
    let text = std::fs::read_to_string(dir.join("config.json")).unwrap();
    let stored = GenConfig::from_stored(serde_json::from_str(&text).unwrap()).unwrap();
    assert_eq!(ds.manifest().unwrap().config, stored);
    ds
}

#[test]
fn a_format_1_babyai_dataset_opens_verifies_and_decodes() {
    let ds = open_fixture("babyai");
    let manifest = ds.manifest().unwrap();
    assert_eq!(manifest.format_version, 1);
    let World::BabyAi(b) = &manifest.config.world else { panic!("a BabyAI configuration") };
    assert_eq!((b.paraphrase, b.frames_tile_size, b.confound.len()), (true, Some(2), 1));
    assert_eq!(manifest.config.tasks(), ds.tasks());
    manifest.config.validate().unwrap();
    assert_eq!(ds.len(), 6);
    let mut buf = ChunkBuffer::default();
    for i in 0..ds.len() {
        let ep = ds.episode(i).unwrap();
        assert!(ep.success && !ep.paraphrase.is_empty());
        let (s, k) = ds.locate(i).unwrap();
        let frames = ds.shards()[s].images(k, "/frames", &mut buf).unwrap();
        assert_eq!(frames.len(), ep.length as usize + 1);
    }
}

#[test]
fn a_format_1_tabletop_dataset_opens_and_its_tasks_move_into_the_world() {
    let ds = open_fixture("tabletop");
    let manifest = ds.manifest().unwrap();
    let World::Tabletop(t) = &manifest.config.world else { panic!("a tabletop configuration") };
    assert_eq!(t.tasks, ["play"]);
    manifest.config.validate().unwrap();
    assert!(manifest.statistics.is_some());
    let rec: TabletopRecord = ds.record(0).unwrap();
    assert_eq!(rec.episode.length, 6);
}

#[test]
fn todays_configuration_round_trips_through_the_stored_reader() {
    for preset in rollout::PRESETS {
        let c = GenConfig::from_preset(&preset);
        assert_eq!(GenConfig::from_stored(serde_json::from_str(&c.to_json()).unwrap()).unwrap(), c);
    }
}
