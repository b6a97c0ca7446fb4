//! Datasets on disk: the same bytes for any number of workers or parts, interrupted runs resume
//! to the same bytes, conflicting runs are refused, and damaged shards give errors naming the file
//! and offset (never a panic, never wrong data).

use rollout::config::World;
use rollout::dataset::{run, RunOptions, CONFIG_FILE, MANIFEST_FILE};
use rollout::{Dataset, GenConfig, GenError, Shard, BABYAI_SMALL};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn config(train: u64, val: u64, shards: u32) -> GenConfig {
    GenConfig {
        train_episodes: train,
        val_episodes: val,
        train_shards: shards,
        val_shards: 1,
        seed: 3,
        ..GenConfig::from_preset(&BABYAI_SMALL)
    }
}

fn tmp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rollout-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn opts(out: &Path, workers: usize) -> RunOptions {
    RunOptions { out: out.to_path_buf(), resume: false, part: 0, num_parts: 1, workers }
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

#[test]
fn one_two_and_four_workers_and_three_parts_write_identical_bytes() {
    let c = config(3000, 300, 5);
    let mut outs = Vec::new();
    for workers in [1, 2, 4] {
        let out = tmp(&format!("workers{workers}"));
        let report = run(&c, &opts(&out, workers), &|_| {}).unwrap();
        assert!(report.complete && report.written.len() == 6 && report.episodes == 3300);
        outs.push(files(&out));
    }
    assert_eq!(outs[0].len(), 8, "6 shards, config.json, manifest.json: {:?}", outs[0].keys());
    assert_eq!(outs[0], outs[1]);
    assert_eq!(outs[0], outs[2]);

    let out = tmp("parts");
    for part in [2, 0, 1] {
        let report = run(&c, &RunOptions { part, num_parts: 3, ..opts(&out, 2) }, &|_| {}).unwrap();
        assert_eq!(report.written.len(), 2);
        assert_eq!(report.complete, part == 1, "the manifest waits for the last part");
        assert_eq!(out.join(MANIFEST_FILE).exists(), part == 1);
    }
    assert_eq!(files(&out), outs[0]);

    let other = tmp("seed");
    run(&GenConfig { seed: 4, ..c }, &opts(&other, 2), &|_| {}).unwrap();
    assert_ne!(files(&other)["train-00000-of-00005.mcap"], outs[0]["train-00000-of-00005.mcap"]);
}

#[test]
fn the_manifest_counts_what_the_shards_hold() {
    let out = tmp("manifest");
    run(&config(1000, 100, 2), &opts(&out, 2), &|_| {}).unwrap();
    let ds = Dataset::open(&out).unwrap();
    ds.verify().unwrap();
    let m = ds.manifest().unwrap();
    assert_eq!(ds.len(), 1100);
    let train = &m.splits["train"];
    assert_eq!((train.episodes, train.shards.len()), (1000, 2));
    assert_eq!(train.task_histogram.iter().sum::<u64>(), 1000);
    assert_eq!(train.length.histogram.iter().sum::<u64>(), 1000);
    let mut lengths = 0;
    let mut tasks = vec![0u64; 6];
    for i in 0..1000 {
        let ep = ds.episode(i).unwrap();
        assert_eq!((ep.split.as_str(), ep.index), ("train", i as u64));
        lengths += ep.length as u64;
        tasks[ep.task as usize] += 1;
    }
    assert_eq!(tasks, train.task_histogram);
    assert!((lengths as f64 / 1000.0 - train.length.mean).abs() < 1e-9);
    let val = ds.episode(1000).unwrap();
    assert_eq!((val.split.as_str(), val.index), ("val", 0));
    assert!(ds.episode(1100).unwrap_err().to_string().contains("out of range"));
}

/// An edit of a manifest's JSON.
type ManifestEdit = fn(&mut serde_json::Value);

/// `manifest.json` with `edit` applied to its JSON, then opened: the error, if any.
fn open_edited(out: &Path, edit: impl Fn(&mut serde_json::Value)) -> Option<String> {
    let path = out.join(MANIFEST_FILE);
    let original = std::fs::read_to_string(&path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&original).unwrap();
    edit(&mut v);
    std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let err = Dataset::open(out).err().map(|e| e.to_string());
    std::fs::write(&path, original).unwrap();
    err
}

#[test]
fn every_figure_of_the_manifest_is_checked_against_the_shards_on_open() {
    let out = tmp("manifest-integrity");
    run(&config(500, 60, 2), &opts(&out, 2), &|_| {}).unwrap();
    assert_eq!(open_edited(&out, |_| {}), None);
    let cases: [(&str, ManifestEdit); 11] = [
        ("splits lists no shards", |v| v["splits"] = serde_json::json!({})),
        ("splits.train.episodes is 440; the shards hold 500", |v| {
            v["splits"]["train"]["episodes"] = 440.into()
        }),
        ("splits.val.states is 1; the shards hold", |v| v["splits"]["val"]["states"] = 1.into()),
        ("splits.train.successes is 0; the shards hold", |v| v["splits"]["train"]["successes"] = 0.into()),
        ("splits.train.task_histogram is [", |v| v["splits"]["train"]["task_histogram"][0] = 0.into()),
        ("splits.train.task_histogram is 5 entries; the shards hold 6 tasks", |v| {
            v["splits"]["train"]["task_histogram"].as_array_mut().unwrap().pop();
        }),
        ("splits.train.length.max is 999", |v| v["splits"]["train"]["length"]["max"] = 999.into()),
        ("splits.train.length.mean is 1.5", |v| v["splits"]["train"]["length"]["mean"] = 1.5.into()),
        ("splits.train.length.histogram is [", |v| v["splits"]["train"]["length"]["histogram"][1] = 7.into()),
        ("splits.train.shards[1].bytes is 12", |v| v["splits"]["train"]["shards"][1]["bytes"] = 12.into()),
        ("holds train episodes 250.. x250, the manifest lists train episodes 250.. x240", |v| {
            v["splits"]["train"]["shards"][1]["episodes"] = 240.into()
        }),
    ];
    for (want, edit) in cases {
        let err =
            open_edited(&out, edit).unwrap_or_else(|| panic!("accepted a manifest that should fail: {want}"));
        assert!(err.contains(want), "{err}\nshould say: {want}");
    }
    // The checksums are verify()'s: a flipped digest opens but does not verify.
    let path = out.join(MANIFEST_FILE);
    let text = std::fs::read_to_string(&path).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&text).unwrap();
    v["splits"]["val"]["shards"][0]["sha256"] = "00".repeat(32).into();
    std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let err = Dataset::open(&out).unwrap().verify().unwrap_err().to_string();
    assert!(err.contains("checksum mismatch"), "{err}");
}

#[test]
fn resume_keeps_finished_shards_and_redoes_the_rest_to_the_same_bytes() {
    let c = config(2000, 200, 4);
    let whole = tmp("whole");
    run(&c, &opts(&whole, 2), &|_| {}).unwrap();
    let out = tmp("resumed");
    run(&c, &opts(&out, 2), &|_| {}).unwrap();
    // What a kill leaves: a missing shard, a half-written temp file, no manifest.
    std::fs::remove_file(out.join("train-00002-of-00004.mcap")).unwrap();
    std::fs::write(out.join("train-00002-of-00004.mcap.tmp-1-0"), b"partial").unwrap();
    std::fs::remove_file(out.join(MANIFEST_FILE)).unwrap();
    let e = run(&c, &opts(&out, 2), &|_| {}).unwrap_err();
    assert!(matches!(e, GenError::Conflict(_)) && e.to_string().contains("--resume"), "{e}");
    std::fs::remove_file(out.join(CONFIG_FILE)).unwrap();
    let e = run(&c, &opts(&out, 2), &|_| {}).unwrap_err();
    assert!(e.to_string().contains("--resume"), "shards without config.json are still a started run: {e}");
    let report = run(&c, &RunOptions { resume: true, ..opts(&out, 1) }, &|_| {}).unwrap();
    assert_eq!(report.written, ["train-00002-of-00004.mcap"]);
    assert_eq!(report.kept.len(), 4);
    assert_eq!(files(&out), files(&whole));
    // A shard copied over another is caught, not counted twice.
    std::fs::copy(out.join("train-00001-of-00004.mcap"), out.join("train-00002-of-00004.mcap")).unwrap();
    let e = run(&c, &RunOptions { resume: true, ..opts(&out, 1) }, &|_| {}).unwrap_err();
    assert!(
        e.to_string().contains("holds train shard 1 of 4")
            && e.to_string().contains("expected train shard 2"),
        "{e}"
    );
    assert!(rollout::finalize(&out).unwrap_err().to_string().contains("expected train shard 2"));
    std::fs::copy(whole.join("train-00002-of-00004.mcap"), out.join("train-00002-of-00004.mcap")).unwrap();
    // A different configuration never mixes into an existing directory.
    let e = run(
        &{
            let mut p = c.clone();
            let World::BabyAi(b) = &mut p.world else { unreachable!("a BabyAI preset") };
            b.paraphrase = true;
            p
        },
        &RunOptions { resume: true, ..opts(&out, 1) },
        &|_| {},
    )
    .unwrap_err();
    assert!(e.to_string().contains("fields differing: paraphrase"), "{e}");
    assert!(e.to_string().contains(CONFIG_FILE), "{e}");
}

#[test]
fn sigkilled_generation_resumes_to_the_uninterrupted_bytes() {
    let bin = env!("CARGO_BIN_EXE_gen-dataset");
    let args = |out: &Path| {
        let mut a: Vec<String> =
            "--preset babyai-play --episodes 150000 --val-episodes 0 --shards 30 --workers 1 --quiet"
                .split(' ')
                .map(String::from)
                .collect();
        a.extend(["--out".to_string(), out.display().to_string()]);
        a
    };
    let killed = tmp("killed");
    let mut child = std::process::Command::new(bin).args(args(&killed)).spawn().unwrap();
    let shard = |dir: &Path| {
        std::fs::read_dir(dir).map_or(0, |d| {
            d.filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "mcap")).count()
        })
    };
    let t = std::time::Instant::now();
    while shard(&killed) < 3 && t.elapsed().as_secs() < 60 {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let done = shard(&killed);
    assert!((3..30).contains(&done), "killed after {done} of 30 shards");
    assert!(!killed.join(MANIFEST_FILE).exists());
    let st = std::process::Command::new(bin).args(args(&killed)).arg("--resume").status().unwrap();
    assert!(st.success());
    let whole = tmp("unkilled");
    assert!(std::process::Command::new(bin).args(args(&whole)).status().unwrap().success());
    assert_eq!(files(&killed), files(&whole));
}

fn small_shard(name: &str) -> (PathBuf, Vec<u8>) {
    let out = tmp(name);
    run(&config(3, 0, 1), &opts(&out, 1), &|_| {}).unwrap();
    let path = out.join("train-00000-of-00001.mcap");
    let bytes = std::fs::read(&path).unwrap();
    (path, bytes)
}

#[test]
fn truncated_shards_are_errors_naming_the_file() {
    let (path, bytes) = small_shard("truncated");
    for keep in [0, 7, bytes.len() / 2, bytes.len() - 1] {
        std::fs::write(&path, &bytes[..keep]).unwrap();
        let e = Shard::open(&path).unwrap_err().to_string();
        assert!(e.contains(&path.display().to_string()) && e.contains("truncated"), "{e}");
    }
}

#[test]
fn every_single_bit_flip_is_an_error_or_harmless_never_a_panic_or_wrong_data() {
    let (path, bytes) = small_shard("flips");
    let good: Vec<_> = {
        let s = Shard::open(&path).unwrap();
        (0..s.len()).map(|k| s.episode(k).unwrap()).collect()
    };
    let (mut errors, mut harmless) = (0, 0);
    for at in 0..bytes.len() {
        let mut bad = bytes.clone();
        bad[at] ^= 0x10;
        std::fs::write(&path, &bad).unwrap();
        let outcome = std::panic::catch_unwind(|| match Shard::open(&path) {
            Err(e) => Err(e.to_string()),
            Ok(s) => {
                (0..s.len()).map(|k| s.episode(k).map_err(|e| e.to_string())).collect::<Result<Vec<_>, _>>()
            }
        });
        match outcome.unwrap_or_else(|_| panic!("panic on a flip at byte {at}")) {
            Err(e) => {
                assert!(e.contains(&path.display().to_string()), "{e}");
                errors += 1;
            }
            Ok(eps) => {
                assert_eq!(eps, good, "a flip at byte {at} of {} gave wrong data silently", bytes.len());
                harmless += 1;
            }
        }
    }
    // Harmless flips fall in records the reader does not need (statistics, repeated schemas,
    // message indexes, timestamps); everything it uses is checked.
    assert!(errors > bytes.len() / 4, "{errors} errors, {harmless} harmless flips");
}

#[test]
fn a_flip_inside_an_episode_names_the_episode_and_its_offset() {
    let (path, mut bytes) = small_shard("chunkflip");
    let s = Shard::open(&path).unwrap();
    let at = s.index()[1].offset;
    drop(s);
    bytes[at as usize + 80] ^= 0x01; // inside the compressed records of episode 1
    std::fs::write(&path, &bytes).unwrap();
    let s = Shard::open(&path).unwrap();
    assert!(s.episode(0).is_ok() && s.episode(2).is_ok());
    let e = s.episode(1).unwrap_err().to_string();
    assert!(e.contains(&format!("at byte offset {at}")) && e.contains("episode 1"), "{e}");
}

#[test]
fn inspect_summarises_and_writes_a_png_strip_and_a_gif() {
    let bin = env!("CARGO_BIN_EXE_gen-dataset");
    let out = tmp("inspect");
    run(&config(40, 10, 1), &opts(&out, 1), &|_| {}).unwrap();
    let text = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        (
            o.status.success(),
            String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr),
        )
    };
    let dir = out.display().to_string();
    let (ok, summary) = text(&["inspect", &dir, "--verify"]);
    assert!(ok, "{summary}");
    assert!(
        summary.contains("50 episodes in 2 shards") && summary.contains("checksums: all 2 shards match"),
        "{summary}"
    );
    assert!(summary.contains("train: 40 episodes") && summary.contains("Custom-GoToObjK-v0"), "{summary}");
    let (png, gif) = (out.join("ep.png"), out.join("ep.gif"));
    let (ok, shown) = text(&[
        "inspect",
        &dir,
        "--episode",
        "41",
        "--png",
        &png.display().to_string(),
        "--gif",
        &gif.display().to_string(),
        "--tile",
        "5",
    ]);
    assert!(ok, "{shown}");
    let ep = Dataset::open(&out).unwrap().episode(41).unwrap();
    assert_eq!(ep.split, "val");
    assert!(shown.contains(&format!("mission: {}", ep.mission)), "{shown}");
    let decoder = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&png).unwrap()));
    let info = decoder.read_info().unwrap().info().clone();
    let states = ep.len() as u32 + 1;
    assert_eq!((info.width, info.height), (states * 40 + (states - 1) * 2, 40));
    let mut frames = 0;
    let mut d = gif::DecodeOptions::new();
    d.set_color_output(gif::ColorOutput::RGBA);
    let mut reader = d.read_info(std::fs::File::open(&gif).unwrap()).unwrap();
    while reader.read_next_frame().unwrap().is_some() {
        frames += 1;
    }
    assert_eq!(frames, states);
    let (ok, err) = text(&["inspect", &dir, "--episode", "50"]);
    assert!(!ok && err.contains("out of range"), "{err}");
    let (ok, err) = text(&[
        "--preset",
        "babyai-small",
        "--out",
        &dir,
        "--episodes",
        "40",
        "--val-episodes",
        "10",
        "--shards",
        "1",
        "--seed",
        "3",
    ]);
    assert!(!ok && err.contains("--resume"), "{err}");
}

#[test]
fn bad_options_exit_with_a_message_and_status_2_never_a_panic() {
    let bin = env!("CARGO_BIN_EXE_gen-dataset");
    let out = tmp("bad-options");
    let dir = out.join("ds").display().to_string();
    let status = |args: &[&str]| {
        let o = std::process::Command::new(bin).args(args).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    let cases: [(&[&str], &str); 5] = [
        // Satisfiable pairs that leave no type for the level's red goal: a clean generation error.
        (
            &[
                "--levels",
                "Custom-GoToColorR-v0",
                "--confound",
                "key:green,ball:blue,box:grey",
                "--episodes",
                "2",
            ],
            "every type is paired with another colour",
        ),
        (&["--episodes", "-1"], "unexpected argument '-1'"),
        (&["--levels", "BabyAI-Nope-v0", "--episodes", "2"], "unknown level"),
        (
            &["--levels", "BabyAI-GoToLocal-v0", "--episodes", "18446744073709551615", "--val-episodes", "2"],
            "a dataset can index",
        ),
        (&["inspect", "/nonexistent/dataset", "--tile", "0"], "--tile"),
    ];
    for (args, want) in cases {
        let mut argv = args.to_vec();
        if argv[0] != "inspect" {
            argv.extend(["--out", &dir, "--quiet"]);
        }
        let (code, err) = status(&argv);
        assert_eq!(code, Some(2), "{argv:?}: {err}");
        assert!(err.contains(want) && !err.contains("panicked"), "{argv:?}: {err}\nshould say: {want}");
    }
}

#[test]
fn a_datasets_own_episodes_imported_rebuild_it_byte_for_byte() {
    let c = config(400, 40, 3);
    let out = tmp("import-source");
    run(&c, &opts(&out, 2), &|_| {}).unwrap();
    let ds = Dataset::open(&out).unwrap();
    let mut episodes: Vec<_> = (0..ds.len()).map(|i| ds.episode(i).unwrap()).collect();
    episodes.reverse(); // the order given does not matter: the plan places each one
    let copy = tmp("import-copy");
    let report = rollout::import_babyai(&c, &opts(&copy, 2), episodes.clone(), &|_| {}).unwrap();
    assert!(report.complete);
    assert_eq!(files(&copy), files(&out));

    // Episodes of another configuration, a missing one, or a damaged one are refused by name.
    let err = rollout::import_babyai(
        &GenConfig { seed: 4, ..c.clone() },
        &opts(&tmp("import-other"), 1),
        episodes.clone(),
        &|_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("has no stored episode") && err.contains("another configuration"), "{err}");
    let err = rollout::import_babyai(&c, &opts(&tmp("import-short"), 1), episodes[1..].to_vec(), &|_| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("439 episodes given, but the configuration plans 440"), "{err}");
    let mut bad = episodes.clone();
    bad[5].actions.pop();
    let err = rollout::import_babyai(&c, &opts(&tmp("import-bad"), 1), bad, &|_| {}).unwrap_err().to_string();
    assert!(err.contains(&format!("episode {} {}", episodes[5].split, episodes[5].index)), "{err}");
}
