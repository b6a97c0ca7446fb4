//! The tabletop world's episodes (`nlgoals.TabletopEpisode`, in [`episode`]): play — the scripted experts chained with
//! noise, labelled CALVIN-style with language windows (spec §4.3) — and language windows alone,
//! cut from play directed at one task. Camera frames go on Foxglove `RawImage` channels beside
//! each message; the manifest gets normalisation statistics ([`TabletopStatistics`]).

pub mod episode;
pub mod statistics;

pub use episode::{TabletopEpisode, TabletopRecord};
pub use statistics::TabletopStatistics;

use crate::record::ImageStream;
use crate::source::{EpisodeSource, SourceError};
use serde::{Deserialize, Serialize};
use tabletop::annotate::{annotate, AnnotateConfig};
use tabletop::camera::Camera;
use tabletop::play::{generate_play, generate_play_observed, PlayConfig, PlayEpisode};
use tabletop::render::{RgbdImage, Triangle};
use tabletop::scene::Scene;
use tabletop::{TabletopEnv, TabletopError, Task};

/// Schema name of tabletop episode messages.
pub const TABLETOP_SCHEMA: &str = "nlgoals.TabletopEpisode";
/// The one task name of a play dataset.
pub const PLAY_TASK: &str = "play";
/// Cameras a dataset can store: (name, topic, frame id, encoding, bytes per pixel).
pub const CAMERAS: [(&str, &str, &str, &str, u32); 4] = [
    ("rgb_static", "/rgb_static", "static_camera", "rgb8", 3),
    ("depth_static", "/depth_static", "static_camera", "32FC1", 4),
    ("rgb_gripper", "/rgb_gripper", "gripper_camera", "rgb8", 3),
    ("depth_gripper", "/depth_gripper", "gripper_camera", "32FC1", 4),
];
/// Steps of play before a language episode's task is attempted: a window's task must end after
/// its 48th frame (spec §4.3), so play directed at once would label only slow tasks.
pub const LEAD_IN: usize = 40;
pub use tabletop::{ROBOT_OBS, SCENE_OBS};
/// Length of an action.
pub const ACTION: usize = 7;

/// What kind of tabletop episodes a dataset holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TabletopMode {
    /// Long play episodes with their language windows listed inside.
    Play,
    /// One language window per episode, of the episode's task.
    Lang,
}

/// The tabletop's settings in a generator configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TabletopGen {
    /// Task names, task id = index: `["play"]`, or the tabletop tasks of language windows
    /// (absent in a format-1 tabletop part, whose tasks were the configuration's `levels`).
    #[serde(default)]
    pub tasks: Vec<String>,
    /// Play episodes or language windows.
    pub mode: TabletopMode,
    /// Actions per play episode (lang: per play attempt the window is cut from).
    pub steps: u32,
    /// Standard deviation of the noise on the experts' motion commands.
    pub action_noise: f64,
    /// Steps after which an expert's attempt is abandoned.
    pub max_task_steps: u32,
    /// Cameras stored, a subset of [`CAMERAS`]' names.
    pub cameras: Vec<String>,
    /// CALVIN scenes played in (letters, e.g. `["A", "B", "C"]`): the episode of seed `s` is in
    /// `scenes[s % len]`. Absent (scene D alone) in configurations written before scenes existed.
    #[serde(default = "scene_d", skip_serializing_if = "is_scene_d")]
    pub scenes: Vec<String>,
}

fn scene_d() -> Vec<String> {
    vec!["D".to_string()]
}

fn is_scene_d(scenes: &Vec<String>) -> bool {
    *scenes == scene_d()
}

impl TabletopGen {
    /// Check every field; the message names the field at fault.
    pub fn validate(&self) -> Result<(), String> {
        let levels: &[String] = &self.tasks;
        if levels.is_empty() {
            return Err("levels: no levels given".into());
        }
        match self.mode {
            TabletopMode::Play if levels != [PLAY_TASK] => {
                return Err(format!(
                    "levels: a tabletop play dataset has the one task {PLAY_TASK:?}, got {levels:?}"
                ))
            }
            TabletopMode::Lang => {
                if let Some(l) = levels.iter().find(|l| Task::from_name(l).is_none()) {
                    return Err(format!("levels: {l:?} is not a tabletop task (see `gen-dataset levels`)"));
                }
                let window = AnnotateConfig::default().window as u32;
                if self.steps <= window {
                    return Err(format!(
                        "tabletop.steps: {} is too short for a {window}-frame window",
                        self.steps
                    ));
                }
            }
            TabletopMode::Play => {}
        }
        if !(1..=1_000_000).contains(&self.steps) {
            return Err(format!("tabletop.steps: {} is not in 1..=1000000", self.steps));
        }
        if !(self.action_noise.is_finite() && (0.0..=1.0).contains(&self.action_noise)) {
            return Err(format!("tabletop.action_noise: {} is not in [0, 1]", self.action_noise));
        }
        if self.max_task_steps == 0 {
            return Err("tabletop.max_task_steps: must be at least 1".into());
        }
        if self.scenes.is_empty() {
            return Err("tabletop.scenes: give at least one of A, B, C, D".into());
        }
        for (k, name) in self.scenes.iter().enumerate() {
            if Scene::from_name(name).is_none() {
                return Err(format!("tabletop.scenes: unknown scene {name:?} (known: A, B, C, D)"));
            }
            if self.scenes[..k].contains(name) {
                return Err(format!("tabletop.scenes: {name:?} given twice"));
            }
        }
        for (k, c) in self.cameras.iter().enumerate() {
            if !CAMERAS.iter().any(|cam| cam.0 == c) {
                let names: Vec<_> = CAMERAS.iter().map(|c| c.0).collect();
                return Err(format!("tabletop.cameras: unknown camera {c:?} (known: {})", names.join(", ")));
            }
            if self.cameras[..k].contains(c) {
                return Err(format!("tabletop.cameras: {c:?} given twice"));
            }
        }
        Ok(())
    }

    /// Topics of the stored cameras, in [`CAMERAS`] order.
    pub fn image_topics(&self) -> Vec<String> {
        CAMERAS.iter().filter(|c| self.cameras.iter().any(|n| n == c.0)).map(|c| c.1.to_string()).collect()
    }

    /// The scene the episode of `seed` is played in.
    pub fn scene_of(&self, seed: u64) -> Scene {
        let name = &self.scenes[(seed % self.scenes.len() as u64) as usize];
        Scene::from_name(name).expect("scenes are validated")
    }

    /// How the play of the episode of `seed` is generated.
    pub fn play_config(&self, target: Option<Task>, seed: u64) -> PlayConfig {
        PlayConfig {
            steps: self.steps as usize,
            action_noise: self.action_noise,
            max_task_steps: self.max_task_steps as usize,
            target,
            lead_in: LEAD_IN,
            scene: self.scene_of(seed),
            ..PlayConfig::default()
        }
    }
}

/// Renders the stored cameras of an env state into image streams.
#[derive(Clone, Debug)]
struct CameraRecorder {
    /// Indices into [`CAMERAS`] of the stored cameras.
    selected: Vec<usize>,
    triangles: Vec<Triangle>,
    static_image: RgbdImage,
    gripper_image: RgbdImage,
}

impl CameraRecorder {
    fn new(cameras: &[String]) -> Self {
        Self {
            selected: (0..CAMERAS.len()).filter(|&k| cameras.iter().any(|c| c == CAMERAS[k].0)).collect(),
            triangles: Vec::new(),
            static_image: RgbdImage::for_camera(&Camera::static_camera()),
            gripper_image: RgbdImage::for_camera(&Camera::gripper_camera(&nalgebra::Isometry3::identity())),
        }
    }

    /// Empty streams, one per stored camera, reusing `streams`' buffers.
    fn start(&self, streams: &mut Vec<ImageStream>) {
        streams.truncate(self.selected.len());
        streams.resize_with(self.selected.len(), ImageStream::default);
        for (stream, &k) in streams.iter_mut().zip(&self.selected) {
            let (_, topic, frame_id, encoding, pixel_bytes) = CAMERAS[k];
            let image = if k < 2 { &self.static_image } else { &self.gripper_image };
            let mut data = std::mem::take(&mut stream.data);
            data.clear();
            *stream = ImageStream {
                topic,
                frame_id,
                encoding,
                width: image.width as u32,
                height: image.height as u32,
                pixel_bytes,
                data,
            };
        }
    }

    /// Append the env's current frame to every stream.
    fn record(&mut self, env: &TabletopEnv, streams: &mut [ImageStream]) {
        if self.selected.is_empty() {
            return;
        }
        env.world().render_cameras(&mut self.triangles, &mut self.static_image, &mut self.gripper_image);
        for (stream, &k) in streams.iter_mut().zip(&self.selected) {
            let image = if k < 2 { &self.static_image } else { &self.gripper_image };
            if k % 2 == 0 {
                stream.data.extend_from_slice(&image.rgb);
            } else {
                stream.data.extend(image.depth.iter().flat_map(|d| d.to_le_bytes()));
            }
        }
    }
}

/// Play on the tabletop: a play dataset's episodes, or language windows of the listed tasks.
#[derive(Clone, Debug)]
pub struct TabletopSource {
    names: Vec<String>,
    tasks: Vec<Option<Task>>,
    config: TabletopGen,
    cameras: CameraRecorder,
}

impl TabletopSource {
    /// A source for `config`'s tasks (`["play"]`, or tabletop task names).
    pub fn new(config: &TabletopGen) -> Result<Self, SourceError> {
        let levels = &config.tasks;
        config.validate().map_err(|_| SourceError::UnknownTask(levels.join(",")))?;
        Ok(Self {
            names: levels.to_vec(),
            tasks: levels.iter().map(|l| Task::from_name(l)).collect(),
            config: config.clone(),
            cameras: CameraRecorder::new(&config.cameras),
        })
    }

    fn fill(&self, play: &PlayEpisode, range: std::ops::RangeInclusive<usize>, out: &mut TabletopEpisode) {
        let (start, end) = (*range.start(), *range.end());
        for t in range {
            out.robot_obs.extend_from_slice(&play.observations[t].robot_obs);
            out.scene_obs.extend_from_slice(&play.observations[t].scene_obs);
        }
        for t in start..end {
            // CALVIN's `actions` are the next frame's TCP and the gripper command; its
            // `rel_actions` are derived from them and this frame's proprioception.
            let next = &play.observations[t + 1].robot_obs;
            let mut action = [0.0; 7];
            action[..6].copy_from_slice(&next[..6]);
            action[6] = play.actions[t][6];
            out.actions.extend_from_slice(&action);
            let rel = tabletop::env::to_relative_action(&action, &play.observations[t].robot_obs);
            out.rel_actions.extend_from_slice(&rel);
        }
        out.length = (end - start) as u32;
        out.window_start = start as u32;
    }
}

impl EpisodeSource for TabletopSource {
    type Record = TabletopRecord;

    fn tasks(&self) -> &[String] {
        &self.names
    }

    fn attempt(&mut self, task: usize, seed: u64, out: &mut TabletopRecord) -> Result<(), SourceError> {
        let ep = &mut out.episode;
        ep.clear();
        ep.scene = self.config.scene_of(seed).name().to_string();
        ep.task = task as u32;
        ep.level.clone_from(&self.names[task]);
        ep.seed = seed;
        let err = |error: TabletopError| SourceError::Env {
            task: self.names[task].clone(),
            seed,
            error: error.to_string(),
        };
        let recorder = &mut self.cameras;
        recorder.start(&mut out.images);
        let annotation = AnnotateConfig::default();
        match self.tasks[task] {
            None => {
                let play =
                    match generate_play_observed(seed, &self.config.play_config(None, seed), |_, env| {
                        recorder.record(env, &mut out.images)
                    }) {
                        Err(TabletopError::SamplingFailed { .. }) => return Ok(()),
                        other => other.map_err(err)?,
                    };
                let ep = &mut out.episode;
                ep.success = play.actions.len() == self.config.steps as usize;
                for (_, a) in annotate(&[&play.infos], &annotation, seed) {
                    ep.ann_start.push(a.start as u32);
                    ep.ann_end.push(a.end as u32);
                    ep.ann_task.push(a.task.name().to_string());
                    ep.ann_instruction.push(a.instruction);
                }
                for s in &play.segments {
                    ep.seg_task.push(s.task.name().to_string());
                    ep.seg_start.push(s.start as u32);
                    ep.seg_end.push(s.end as u32);
                    ep.seg_solved.push(s.solved);
                }
                self.fill(&play, 0..=play.actions.len(), &mut out.episode);
            }
            Some(target) => {
                // Direct play at the task, label it as usual (without a quota: the plan balances
                // tasks), keep the first window of the task.
                let config = self.config.play_config(Some(target), seed);
                let play = match generate_play(seed, &config) {
                    Err(TabletopError::SamplingFailed { .. }) => return Ok(()),
                    other => other.map_err(err)?,
                };
                let unlimited = AnnotateConfig { quota_fraction: f64::INFINITY, ..annotation };
                let Some((_, window)) =
                    annotate(&[&play.infos], &unlimited, seed).into_iter().find(|(_, a)| a.task == target)
                else {
                    return Ok(());
                };
                if !self.cameras.selected.is_empty() {
                    // Replay (deterministic) to render only the window's frames.
                    let recorder = &mut self.cameras;
                    let range = window.start..=window.end;
                    generate_play_observed(seed, &config, |t, env| {
                        if range.contains(&t) {
                            recorder.record(env, &mut out.images)
                        }
                    })
                    .map_err(err)?;
                }
                out.episode.instruction = window.instruction;
                out.episode.success = true;
                self.fill(&play, window.start..=window.end, &mut out.episode);
            }
        }
        Ok(())
    }

    fn image_streams<'a>(&'a mut self, rec: &'a TabletopRecord) -> &'a [ImageStream] {
        &rec.images
    }
}
