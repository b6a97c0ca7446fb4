//! The tabletop's episodes (`nlgoals.TabletopEpisode`): play — the scripted experts chained with
//! noise, labelled CALVIN-style with language windows (spec §4.3) — and language windows alone,
//! cut from play directed at one task. Camera frames go on Foxglove `RawImage` channels beside
//! each message; the manifest gets normalisation statistics ([`TabletopStatistics`]).

use crate::record::{ImageStream, Record};
use crate::schema::{file, identity_fields, repeated, scalar};
use crate::shard::ChunkBuffer;
use crate::source::{EpisodeSource, SourceError};
use prost::Message;
use prost_types::field_descriptor_proto::Type;
use prost_types::{DescriptorProto, FileDescriptorSet};
use serde::{Deserialize, Serialize};
use tabletop::annotate::{annotate, AnnotateConfig};
use tabletop::camera::Camera;
use tabletop::play::{generate_play, generate_play_observed, PlayConfig, PlayEpisode};
use tabletop::render::{RgbdImage, Triangle};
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
/// Length of `robot_obs`.
pub const ROBOT_OBS: usize = 15;
/// Length of `scene_obs`.
pub const SCENE_OBS: usize = 24;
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

/// The tabletop part of a generator configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TabletopGen {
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
}

impl TabletopGen {
    /// Check every field and the task list `levels`; the message names the field at fault.
    pub fn validate(&self, levels: &[String]) -> Result<(), String> {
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

    fn play_config(&self, target: Option<Task>) -> PlayConfig {
        PlayConfig {
            steps: self.steps as usize,
            action_noise: self.action_noise,
            max_task_steps: self.max_task_steps as usize,
            target,
            lead_in: LEAD_IN,
        }
    }
}

/// A tabletop episode, as stored (protobuf `nlgoals.TabletopEpisode`; field numbers are part of
/// the format). An episode of `k = length` actions has `k + 1` states; per-state and per-action
/// vectors are flattened row-major.
#[derive(Clone, PartialEq, prost::Message)]
pub struct TabletopEpisode {
    /// Index of the episode in its split.
    #[prost(uint64, tag = "1")]
    pub index: u64,
    /// `"train"` or `"val"`.
    #[prost(string, tag = "2")]
    pub split: String,
    /// Task id: index into the dataset's task list.
    #[prost(uint32, tag = "3")]
    pub task: u32,
    /// Task name (`play` for play episodes).
    #[prost(string, tag = "4")]
    pub level: String,
    /// The play seed: `generate_play(seed)` with the dataset's settings replays the episode.
    #[prost(uint64, tag = "5")]
    pub seed: u64,
    /// Attempts discarded before it.
    #[prost(uint32, tag = "6")]
    pub retries: u32,
    /// The window's training instruction (lang episodes; empty for play).
    #[prost(string, tag = "7")]
    pub instruction: String,
    /// Number of actions `k`.
    #[prost(uint32, tag = "8")]
    pub length: u32,
    /// Whether the attempt succeeded (play: ran its full length; lang: a window of its task).
    #[prost(bool, tag = "9")]
    pub success: bool,
    /// `k + 1` CALVIN `robot_obs` (15 each).
    #[prost(double, repeated, tag = "10")]
    pub robot_obs: Vec<f64>,
    /// `k + 1` CALVIN `scene_obs` (24 each).
    #[prost(double, repeated, tag = "11")]
    pub scene_obs: Vec<f64>,
    /// `k` absolute actions as CALVIN's `actions`: the next state's TCP position and Euler angles,
    /// and the gripper command.
    #[prost(double, repeated, tag = "12")]
    pub actions: Vec<f64>,
    /// `k` relative actions as commanded (CALVIN's `rel_actions`, in [−1, 1]).
    #[prost(double, repeated, tag = "13")]
    pub rel_actions: Vec<f64>,
    /// Frame of the play episode of `seed` that is this episode's state 0 (0 for play).
    #[prost(uint32, tag = "14")]
    pub window_start: u32,
    /// Language windows of a play episode: first frame of each...
    #[prost(uint32, repeated, tag = "15")]
    pub ann_start: Vec<u32>,
    /// ...last frame (inclusive)...
    #[prost(uint32, repeated, tag = "16")]
    pub ann_end: Vec<u32>,
    /// ...task name...
    #[prost(string, repeated, tag = "17")]
    pub ann_task: Vec<String>,
    /// ...and training instruction.
    #[prost(string, repeated, tag = "18")]
    pub ann_instruction: Vec<String>,
    /// The experts' attempts: task name of each...
    #[prost(string, repeated, tag = "19")]
    pub seg_task: Vec<String>,
    /// ...first action...
    #[prost(uint32, repeated, tag = "20")]
    pub seg_start: Vec<u32>,
    /// ...one past its last action...
    #[prost(uint32, repeated, tag = "21")]
    pub seg_end: Vec<u32>,
    /// ...and whether the oracle saw it done.
    #[prost(bool, repeated, tag = "22")]
    pub seg_solved: Vec<bool>,
}

/// The `FileDescriptorSet` of `nlgoals.TabletopEpisode` (mirrors [`TabletopEpisode`]).
pub fn tabletop_descriptor() -> Vec<u8> {
    use Type::*;
    let mut fields = identity_fields();
    fields.extend([
        scalar("instruction", 7, String),
        scalar("length", 8, Uint32),
        scalar("success", 9, Bool),
        repeated("robot_obs", 10, Double),
        repeated("scene_obs", 11, Double),
        repeated("actions", 12, Double),
        repeated("rel_actions", 13, Double),
        scalar("window_start", 14, Uint32),
        repeated("ann_start", 15, Uint32),
        repeated("ann_end", 16, Uint32),
        repeated("ann_task", 17, String),
        repeated("ann_instruction", 18, String),
        repeated("seg_task", 19, String),
        repeated("seg_start", 20, Uint32),
        repeated("seg_end", 21, Uint32),
        repeated("seg_solved", 22, Bool),
    ]);
    let message =
        DescriptorProto { name: Some("TabletopEpisode".into()), field: fields, ..Default::default() };
    FileDescriptorSet { file: vec![file("nlgoals/TabletopEpisode.proto", "nlgoals", &[], message)] }
        .encode_to_vec()
}

impl TabletopEpisode {
    /// `robot_obs` of state `t`.
    pub fn robot_obs(&self, t: usize) -> &[f64] {
        &self.robot_obs[t * ROBOT_OBS..(t + 1) * ROBOT_OBS]
    }

    /// `scene_obs` of state `t`.
    pub fn scene_obs(&self, t: usize) -> &[f64] {
        &self.scene_obs[t * SCENE_OBS..(t + 1) * SCENE_OBS]
    }

    /// Empty the episode for reuse, keeping its buffers.
    pub fn clear(&mut self) {
        let keep = (
            std::mem::take(&mut self.robot_obs),
            std::mem::take(&mut self.scene_obs),
            std::mem::take(&mut self.actions),
            std::mem::take(&mut self.rel_actions),
        );
        *self = Self::default();
        (self.robot_obs, self.scene_obs, self.actions, self.rel_actions) = keep;
        self.robot_obs.clear();
        self.scene_obs.clear();
        self.actions.clear();
        self.rel_actions.clear();
    }

    /// Check that the columns agree with `length` and values are in range; the message names the
    /// field at fault.
    pub fn validate(&self) -> Result<(), String> {
        let k = self.length as usize;
        let expect = |field: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(format!("field {field} has {got} entries, expected {want} for length {k}"))
            }
        };
        expect("robot_obs", self.robot_obs.len(), (k + 1) * ROBOT_OBS)?;
        expect("scene_obs", self.scene_obs.len(), (k + 1) * SCENE_OBS)?;
        expect("actions", self.actions.len(), k * ACTION)?;
        expect("rel_actions", self.rel_actions.len(), k * ACTION)?;
        for (field, values) in [
            ("robot_obs", &self.robot_obs),
            ("scene_obs", &self.scene_obs),
            ("actions", &self.actions),
            ("rel_actions", &self.rel_actions),
        ] {
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Err(format!("field {field}[{i}] is {}, not finite", values[i]));
            }
        }
        if let Some(i) = self.rel_actions.iter().position(|v| !(-1.0..=1.0).contains(v)) {
            return Err(format!("field rel_actions[{i}] is {}, outside [-1, 1]", self.rel_actions[i]));
        }
        let n = self.ann_start.len();
        expect("ann_end", self.ann_end.len(), n)?;
        expect("ann_task", self.ann_task.len(), n)?;
        expect("ann_instruction", self.ann_instruction.len(), n)?;
        for a in 0..n {
            if self.ann_start[a] >= self.ann_end[a] || self.ann_end[a] as usize > k {
                return Err(format!(
                    "field ann_start/ann_end: window {a} is [{}, {}] in an episode of {} states",
                    self.ann_start[a],
                    self.ann_end[a],
                    k + 1
                ));
            }
        }
        let n = self.seg_task.len();
        expect("seg_start", self.seg_start.len(), n)?;
        expect("seg_end", self.seg_end.len(), n)?;
        expect("seg_solved", self.seg_solved.len(), n)?;
        if let Some(t) = self.ann_task.iter().chain(&self.seg_task).find(|t| Task::from_name(t).is_none()) {
            return Err(format!("field ann_task/seg_task holds {t:?}, not a tabletop task"));
        }
        if self.split != "train" && self.split != "val" {
            return Err(format!("field split is {:?}, expected \"train\" or \"val\"", self.split));
        }
        Ok(())
    }
}

/// A tabletop episode and its camera frames.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TabletopRecord {
    /// The message.
    pub episode: TabletopEpisode,
    /// One stream per stored camera (empty when decoded: read images with `Shard::images`).
    pub images: Vec<ImageStream>,
}

impl Record for TabletopRecord {
    const SCHEMA: &'static str = TABLETOP_SCHEMA;

    fn descriptor() -> Vec<u8> {
        tabletop_descriptor()
    }

    fn encode_message(&self, buf: &mut Vec<u8>) -> Result<(), String> {
        self.episode.encode(buf).map_err(|e| format!("episode {} does not encode: {e}", self.episode.index))
    }

    fn decode_message(bytes: &[u8]) -> Result<Self, String> {
        let episode = TabletopEpisode::decode(bytes).map_err(|e| e.to_string())?;
        Ok(Self { episode, images: Vec::new() })
    }

    fn index(&self) -> u64 {
        self.episode.index
    }

    fn split(&self) -> &str {
        &self.episode.split
    }

    fn task(&self) -> u32 {
        self.episode.task
    }

    fn length(&self) -> u32 {
        self.episode.length
    }

    fn success(&self) -> bool {
        self.episode.success
    }

    fn set_identity(&mut self, index: u64, split: &str, retries: u32) {
        self.episode.index = index;
        split.clone_into(&mut self.episode.split);
        self.episode.retries = retries;
    }

    fn validate(&self) -> Result<(), String> {
        self.episode.validate()
    }

    fn images(&self) -> &[ImageStream] {
        &self.images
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
    /// A source for the task list `levels` (`["play"]`, or tabletop task names) with `config`.
    pub fn new(levels: &[String], config: &TabletopGen) -> Result<Self, SourceError> {
        config.validate(levels).map_err(|_| SourceError::UnknownTask(levels.join(",")))?;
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
            let next = &play.observations[t + 1].robot_obs;
            out.actions.extend_from_slice(&next[..6]);
            out.actions.push(play.actions[t][6]);
            out.rel_actions.extend_from_slice(&play.actions[t]);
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
        ep.task = task as u32;
        ep.level.clone_from(&self.names[task]);
        ep.seed = seed;
        let err = |error| SourceError::Tabletop { task: self.names[task].clone(), seed, error };
        let recorder = &mut self.cameras;
        recorder.start(&mut out.images);
        let annotation = AnnotateConfig::default();
        match self.tasks[task] {
            None => {
                let play = match generate_play_observed(seed, &self.config.play_config(None), |_, env| {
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
                let config = self.config.play_config(Some(target));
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
}

/// Mean and standard deviation of each entry of a vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MeanStd {
    /// Means.
    pub mean: Vec<f64>,
    /// Standard deviations (population).
    pub std: Vec<f64>,
}

/// Smallest and largest value of each entry of a vector.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Bounds {
    /// Minima.
    pub min: Vec<f64>,
    /// Maxima.
    pub max: Vec<f64>,
}

/// Normalisation statistics of a tabletop dataset's training split (CALVIN's `statistics.yaml`:
/// observation mean/std, action bounds), written into the manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TabletopStatistics {
    /// States counted.
    pub states: u64,
    /// Of `robot_obs` (15).
    pub robot_obs: MeanStd,
    /// Of `scene_obs` (24).
    pub scene_obs: MeanStd,
    /// Of the absolute actions (7).
    pub actions: Bounds,
    /// Of the relative actions (7).
    pub rel_actions: Bounds,
}

/// Running sums for [`MeanStd`].
struct Moments {
    n: u64,
    sum: Vec<f64>,
    sq: Vec<f64>,
}

impl Moments {
    fn new(dim: usize) -> Self {
        Self { n: 0, sum: vec![0.0; dim], sq: vec![0.0; dim] }
    }

    fn add(&mut self, values: &[f64]) {
        let dim = self.sum.len();
        for row in values.chunks_exact(dim) {
            self.n += 1;
            for ((s, q), v) in self.sum.iter_mut().zip(&mut self.sq).zip(row) {
                *s += v;
                *q += v * v;
            }
        }
    }

    fn finish(&self) -> MeanStd {
        let n = self.n.max(1) as f64;
        let mean: Vec<f64> = self.sum.iter().map(|s| s / n).collect();
        let std = self.sq.iter().zip(&mean).map(|(q, m)| (q / n - m * m).max(0.0).sqrt()).collect();
        MeanStd { mean, std }
    }
}

fn bounds(b: &mut Bounds, values: &[f64]) {
    for row in values.chunks_exact(b.min.len()) {
        for ((lo, hi), v) in b.min.iter_mut().zip(&mut b.max).zip(row) {
            *lo = lo.min(*v);
            *hi = hi.max(*v);
        }
    }
}

/// Statistics of the episodes of `shards`, in order (so the sums, and the bytes, are the same
/// for any schedule).
pub fn statistics(shards: &[&crate::shard::Shard]) -> Result<TabletopStatistics, crate::shard::DataError> {
    let (mut robot, mut scene) = (Moments::new(ROBOT_OBS), Moments::new(SCENE_OBS));
    let empty = || Bounds { min: vec![f64::INFINITY; ACTION], max: vec![f64::NEG_INFINITY; ACTION] };
    let (mut actions, mut rel) = (empty(), empty());
    let mut buf = ChunkBuffer::default();
    for shard in shards {
        for k in 0..shard.len() {
            let rec: TabletopRecord = shard.record_with(k, &mut buf)?;
            robot.add(&rec.episode.robot_obs);
            scene.add(&rec.episode.scene_obs);
            bounds(&mut actions, &rec.episode.actions);
            bounds(&mut rel, &rec.episode.rel_actions);
        }
    }
    Ok(TabletopStatistics {
        states: robot.n,
        robot_obs: robot.finish(),
        scene_obs: scene.finish(),
        actions,
        rel_actions: rel,
    })
}
