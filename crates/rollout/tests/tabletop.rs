//! Tabletop datasets: play and language presets generate deterministically for any number of
//! workers; stored episodes replay from their seed (states, actions, camera frames); language
//! windows hold their task; statistics match the episodes; bad settings name their field.

use rollout::cli::parse_generate_args;
use rollout::config::World;
use rollout::shard::ChunkBuffer;
use rollout::{run, Dataset, GenConfig, RunOptions, TabletopRecord, TABLETOP_LANG, TABLETOP_PLAY};
use tabletop::camera::Camera;
use tabletop::language::instructions;
use tabletop::play::{generate_play, generate_play_observed, PlayConfig};
use tabletop::render::RgbdImage;
use tabletop::{tasks, Task};

fn config(preset: &str, args: &str) -> GenConfig {
    let argv = format!("gen-dataset --preset {preset} {args}");
    parse_generate_args(argv.split_whitespace().map(String::from)).unwrap().config().unwrap()
}

fn generate(config: &GenConfig, out: &std::path::Path, workers: usize) {
    let opts = RunOptions { out: out.to_path_buf(), resume: false, part: 0, num_parts: 1, workers };
    assert!(run(config, &opts, &|_| {}).unwrap().complete);
}

fn files(dir: &std::path::Path) -> Vec<(String, Vec<u8>)> {
    let mut v: Vec<_> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "mcap" || x == "json"))
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect();
    v.sort();
    v
}

fn play_config(c: &GenConfig) -> PlayConfig {
    let World::Tabletop(t) = &c.world else { panic!("a tabletop configuration") };
    PlayConfig {
        steps: t.steps as usize,
        action_noise: t.action_noise,
        max_task_steps: t.max_task_steps as usize,
        scene: t.scene_of(0),
        ..PlayConfig::default()
    }
}

#[test]
fn play_dataset_is_deterministic_and_replays_from_its_seeds() {
    let c = config(TABLETOP_PLAY.name, "--episodes 3 --val-episodes 1 --steps 120 --shards 2");
    let tmp = std::env::temp_dir().join(format!("tabletop-play-{}", std::process::id()));
    let (a, b) = (tmp.join("a"), tmp.join("b"));
    generate(&c, &a, 1);
    generate(&c, &b, 2);
    assert_eq!(files(&a), files(&b), "same bytes for 1 and 2 workers");

    let ds = Dataset::open(&a).unwrap();
    assert_eq!(ds.len(), 4);
    // Per shard: the schemas' chunk, then per episode its message and 121 states' frames in
    // chunks of 32.
    let chunks: usize = ds.shards().iter().map(|s| s.chunk_count()).sum();
    assert_eq!(chunks, ds.shards().len() + 4 * (1 + 121usize.div_ceil(rollout::shard::FRAMES_PER_CHUNK)));
    let stats = ds.manifest().unwrap().statistics.clone().expect("tabletop manifests carry statistics");
    let mut buf = ChunkBuffer::default();
    let (mut states, mut sum_z) = (0u64, 0.0);
    for i in 0..ds.len() {
        let (s, k) = ds.locate(i).unwrap();
        let shard = &ds.shards()[s];
        let rec: TabletopRecord = shard.record_with(k, &mut buf).unwrap();
        let ep = &rec.episode;
        assert_eq!((ep.length, ep.success, ep.level.as_str()), (120, true, "play"));
        // Replaying the seed gives the stored states, actions and frames.
        let mut frames = Vec::new();
        let mut tris = Vec::new();
        let mut st = RgbdImage::for_camera(&Camera::static_camera());
        let mut gr = RgbdImage::new(84, 84);
        let play = generate_play_observed(ep.seed, &play_config(&c), |t, env| {
            if t % 40 == 0 {
                env.world().render_cameras(&mut tris, &mut st, &mut gr);
                frames.push((t, st.rgb.clone(), gr.rgb.clone()));
            }
        })
        .unwrap();
        for t in 0..=120 {
            assert_eq!(ep.robot_obs(t), play.observations[t].robot_obs, "episode {i} state {t}");
            assert_eq!(ep.scene_obs(t), play.observations[t].scene_obs, "episode {i} state {t}");
        }
        for t in 0..120 {
            assert_eq!(&ep.actions[t * 7..t * 7 + 6], &play.observations[t + 1].robot_obs[..6]);
            assert_eq!(ep.actions[t * 7 + 6], play.actions[t][6]);
            // CALVIN's rel_actions: derived from the absolute action and the state, not the command.
            let action: [f64; 7] = ep.actions[t * 7..t * 7 + 7].try_into().unwrap();
            let rel = tabletop::env::to_relative_action(&action, &play.observations[t].robot_obs);
            assert_eq!(&ep.rel_actions[t * 7..t * 7 + 7], rel);
        }
        let statics = shard.images(k, "/rgb_static", &mut buf).unwrap();
        let grippers = shard.images(k, "/rgb_gripper", &mut buf).unwrap();
        assert_eq!((statics.len(), grippers.len()), (121, 121));
        assert_eq!((statics[0].width, statics[0].height, grippers[0].width), (200, 200, 84));
        for (t, st, gr) in &frames {
            assert_eq!(&statics[*t].data, st, "episode {i} static frame {t}");
            assert_eq!(&grippers[*t].data, gr, "episode {i} gripper frame {t}");
        }
        assert!(shard.images(k, "/depth_static", &mut buf).is_err(), "depth not stored by default");
        // A range of states reads only its chunks and equals the slice of all frames.
        let window = shard.images_range(k, "/rgb_static", 30..70, &mut buf).unwrap();
        assert_eq!(window, statics[30..70]);
        let err = shard.images_range(k, "/rgb_static", 100..122, &mut buf).unwrap_err().to_string();
        assert!(err.contains("states 100..122 out of range (121 states)"), "{err}");
        // Language windows hold the task they name.
        for a in 0..ep.ann_start.len() {
            let task = Task::from_name(&ep.ann_task[a]).unwrap();
            let (s0, s1) = (ep.ann_start[a] as usize, ep.ann_end[a] as usize);
            assert!(tasks(&play.infos[s0], &play.infos[s1]).contains(task));
            assert!(instructions(task).contains(&ep.ann_instruction[a]));
        }
        if ep.split == "train" {
            states += ep.length as u64 + 1;
            sum_z += (0..=120).map(|t| ep.robot_obs(t)[2]).sum::<f64>();
        }
    }
    assert_eq!(stats.states, states);
    assert!((stats.robot_obs.mean[2] - sum_z / states as f64).abs() < 1e-12);
    assert!(stats
        .rel_actions
        .min
        .iter()
        .zip(&stats.rel_actions.max)
        .all(|(lo, hi)| -1.0 <= *lo && lo <= hi && *hi <= 1.0));
    // A BabyAI reader is told what the shard holds.
    let err = ds.episode(0).unwrap_err().to_string();
    assert!(err.contains("holds nlgoals.TabletopEpisode episodes, not nlgoals.Episode"), "{err}");
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn language_windows_complete_their_task() {
    let c = config(
        TABLETOP_LANG.name,
        "--episodes 6 --val-episodes 0 --shards 1 --cameras rgb_static,depth_gripper",
    );
    let tmp = std::env::temp_dir().join(format!("tabletop-lang-{}", std::process::id()));
    generate(&c, &tmp, 0);
    let ds = Dataset::open(&tmp).unwrap();
    let shard = &ds.shards()[0];
    assert_eq!(shard.meta().image_topics, ["/rgb_static", "/depth_gripper"]);
    let mut buf = ChunkBuffer::default();
    let play = play_config(&c);
    for k in 0..shard.len() {
        let rec: TabletopRecord = shard.record_with(k, &mut buf).unwrap();
        let ep = &rec.episode;
        let task = Task::from_name(&ep.level).unwrap();
        assert_eq!(ds.tasks()[ep.task as usize], ep.level);
        assert!(instructions(task).contains(&ep.instruction), "{}", ep.instruction);
        assert!(ep.length == 64 || (33..=48).contains(&ep.length), "window of {} actions", ep.length);
        // The window is the directed play of its seed, and the oracle sees its task done in it.
        let replay = generate_play(
            ep.seed,
            &PlayConfig { target: Some(task), lead_in: rollout::tabletop::LEAD_IN, ..play },
        )
        .unwrap();
        let (s0, s1) = (ep.window_start as usize, ep.window_start as usize + ep.length as usize);
        assert_eq!(ep.robot_obs(0), replay.observations[s0].robot_obs);
        assert!(tasks(&replay.infos[s0], &replay.infos[s1]).contains(task), "{}", ep.level);
        let depth = shard.images(k, "/depth_gripper", &mut buf).unwrap();
        assert_eq!((depth.len(), depth[0].encoding.as_str()), (ep.length as usize + 1, "32FC1"));
        let d = f32::from_le_bytes(depth[0].data[..4].try_into().unwrap());
        assert!(d > 0.0 && d <= 2.0, "gripper depth {d} m");
    }
    std::fs::remove_dir_all(&tmp).unwrap();
}

#[test]
fn bad_tabletop_settings_name_their_field() {
    let err = |args: &str| {
        let argv = format!("gen-dataset {args}");
        parse_generate_args(argv.split_whitespace().map(String::from)).unwrap().config().unwrap_err()
    };
    assert!(err("--preset tabletop-play --cameras rgb_static,thermal").contains("unknown camera \"thermal\""));
    assert!(err("--preset tabletop-play --cameras rgb_static,rgb_static").contains("given twice"));
    assert!(err("--preset tabletop-lang --steps 40").contains("tabletop.steps"));
    assert!(err("--preset tabletop-lang --levels open_drawer,fly").contains("\"fly\" is not a tabletop task"));
    assert!(err("--preset tabletop-play --levels open_drawer").contains("one task \"play\""));
    assert!(err("--preset tabletop-play --confound key:red").starts_with("confound:"));
    assert!(err("--preset tabletop-play --action-noise 2").contains("tabletop.action_noise"));
    assert!(err("--preset babyai-small --steps 10").contains("--steps: applies to the tabletop presets only"));
}

#[test]
fn a_dataset_without_training_episodes_has_no_statistics_and_opens() {
    let c = config("tabletop-play", "--episodes 0 --val-episodes 1 --steps 20");
    let out = std::env::temp_dir().join(format!("rollout-tabletop-val-only-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    generate(&c, &out, 1);
    let ds = Dataset::open(&out).expect("a val-only dataset opens");
    assert_eq!(ds.len(), 1);
    assert!(ds.manifest().expect("manifest").statistics.is_none());
}
