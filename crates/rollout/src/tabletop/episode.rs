//! The tabletop's episode message (`nlgoals.TabletopEpisode`, its schema and checks) and its
//! record: the message and its camera streams.

use super::{ACTION, ROBOT_OBS, SCENE_OBS, TABLETOP_SCHEMA};
use crate::record::{FrameChunks, ImageStream, Record};
use crate::schema::{file, identity_fields, repeated, scalar};
use crate::shard::FRAMES_PER_CHUNK;
use prost::Message;
use prost_types::field_descriptor_proto::Type;
use prost_types::{DescriptorProto, FileDescriptorSet};
use tabletop::Task;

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
    /// `k` relative actions as CALVIN defines `rel_actions` (`tabletop::env::to_relative_action`
    /// of `actions` and `robot_obs`, in [−1, 1]); not the noisy commands play applied.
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
    /// CALVIN's name of the scene played in (`calvin_scene_D`; empty in datasets written before
    /// scenes existed, which are all scene D).
    #[prost(string, tag = "23")]
    pub scene: String,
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
        scalar("scene", 23, String),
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
    const FRAME_CHUNKS: FrameChunks = FrameChunks::Groups(FRAMES_PER_CHUNK);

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
}
