//! One recorded episode: the `nlgoals.Episode` protobuf message stored in shards.
//!
//! Step convention: an episode of `k = length` actions stores `k + 1` states, state `t` being the
//! world before action `t` and state `k` the final (goal) state; `rewards[t]` is the reward of
//! action `t`. The thesis' reference stored `k + 1` frames and `k + 1` actions, the last being the
//! bot's action *after* success (BabyAISmall: always `done`); that action and its reward are kept
//! in `post_action` / `post_reward`, so a loader can produce either convention.
//!
//! States are columnar: `grids` holds `k + 1` Minigrid grid encodings (`grid.encode()`, laid out
//! `[x][y][channel]`, without the agent), `poses` `k + 1` triples `(x, y, dir)` and `carrying`
//! `k + 1` encodings of the carried object (`(0, 0, 0)` for none) — everything needed to re-render
//! a frame exactly.

use super::paraphrase::paraphrase;
use crate::record::{FrameChunks, Record};
use crate::schema::{file, identity_fields, optional, repeated, scalar};
use gridworld::grid::decode_object;
use nprandom::NpRandom;
use prost::Message;
use prost_types::field_descriptor_proto::Type;
use prost_types::{DescriptorProto, FileDescriptorSet, OneofDescriptorProto};

/// Schema name of the episode messages.
pub const EPISODE_SCHEMA: &str = "nlgoals.Episode";

/// Minigrid's encoding of an empty cell.
const EMPTY_CELL: [u8; 3] = [1, 0, 0];

/// A demonstration, as stored (protobuf `nlgoals.Episode`; field numbers are part of the format).
#[derive(Clone, PartialEq, prost::Message)]
pub struct Episode {
    /// Index of the episode in its split.
    #[prost(uint64, tag = "1")]
    pub index: u64,
    /// `"train"` or `"val"`.
    #[prost(string, tag = "2")]
    pub split: String,
    /// Task id: index into the dataset's task list.
    #[prost(uint32, tag = "3")]
    pub task: u32,
    /// Level (env) id of the task, e.g. `Custom-GoToObjK-v0`.
    #[prost(string, tag = "4")]
    pub level: String,
    /// The env seed that produced this episode.
    #[prost(uint64, tag = "5")]
    pub seed: u64,
    /// Attempts discarded before it (the bot failed or did not succeed).
    #[prost(uint32, tag = "6")]
    pub retries: u32,
    /// The env's instruction.
    #[prost(string, tag = "7")]
    pub mission: String,
    /// The paraphrased instruction (empty when the dataset has no paraphrases).
    #[prost(string, tag = "8")]
    pub paraphrase: String,
    /// Grid width in cells.
    #[prost(uint32, tag = "9")]
    pub width: u32,
    /// Grid height in cells.
    #[prost(uint32, tag = "10")]
    pub height: u32,
    /// The env's step limit (rewards are `1 - 0.9 * steps / max_steps`).
    #[prost(uint32, tag = "11")]
    pub max_steps: u32,
    /// Number of actions `k`.
    #[prost(uint32, tag = "12")]
    pub length: u32,
    /// `k + 1` grid encodings of `width * height * 3` bytes.
    #[prost(bytes = "vec", tag = "13")]
    pub grids: Vec<u8>,
    /// `k + 1` agent poses `(x, y, dir)`; dir 0 = east, 1 = south, 2 = west, 3 = north.
    #[prost(bytes = "vec", tag = "14")]
    pub poses: Vec<u8>,
    /// `k + 1` carried-object encodings `(type, colour, state)`.
    #[prost(bytes = "vec", tag = "15")]
    pub carrying: Vec<u8>,
    /// `k` actions (Minigrid's 0..6).
    #[prost(bytes = "vec", tag = "16")]
    pub actions: Vec<u8>,
    /// `k` rewards.
    #[prost(float, repeated, tag = "17")]
    pub rewards: Vec<f32>,
    /// Whether the mission was accomplished.
    #[prost(bool, tag = "18")]
    pub success: bool,
    /// The bot's action in the final state (the reference's `k + 1`-th action), if it had one.
    #[prost(uint32, optional, tag = "19")]
    pub post_action: Option<u32>,
    /// The reward of `post_action`.
    #[prost(float, optional, tag = "20")]
    pub post_reward: Option<f32>,
}

impl Episode {
    /// Number of actions.
    pub fn len(&self) -> usize {
        self.length as usize
    }

    /// Whether no action was taken.
    pub fn is_empty(&self) -> bool {
        self.length == 0
    }

    /// Bytes of one grid encoding.
    pub fn grid_bytes(&self) -> usize {
        self.width as usize * self.height as usize * 3
    }

    /// Grid encoding of state `t`.
    pub fn grid(&self, t: usize) -> &[u8] {
        let n = self.grid_bytes();
        &self.grids[t * n..(t + 1) * n]
    }

    /// Agent `(x, y, dir)` in state `t`.
    pub fn pose(&self, t: usize) -> [u8; 3] {
        self.poses[t * 3..t * 3 + 3].try_into().expect("3 bytes")
    }

    /// Empty the episode for reuse, keeping its buffers.
    pub fn clear(&mut self) {
        self.length = 0;
        self.grids.clear();
        self.poses.clear();
        self.carrying.clear();
        self.actions.clear();
        self.rewards.clear();
        self.post_action = None;
        self.post_reward = None;
        self.paraphrase.clear();
    }

    /// Check that the columns agree with `length` and the grid size, and that values are in range;
    /// the message says which field is wrong.
    pub fn validate(&self) -> Result<(), String> {
        let k = self.len();
        let expect = |field: &str, got: usize, want: usize| {
            if got == want {
                Ok(())
            } else {
                Err(format!("field {field} has {got} entries, expected {want} for length {k}"))
            }
        };
        if self.width == 0 || self.height == 0 || self.width > 255 || self.height > 255 {
            return Err(format!("grid size {}x{} is out of range", self.width, self.height));
        }
        expect("grids", self.grids.len(), (k + 1) * self.grid_bytes())?;
        expect("poses", self.poses.len(), (k + 1) * 3)?;
        expect("carrying", self.carrying.len(), (k + 1) * 3)?;
        expect("actions", self.actions.len(), k)?;
        expect("rewards", self.rewards.len(), k)?;
        if let Some(a) = self.actions.iter().find(|&&a| a > 6) {
            return Err(format!("field actions holds {a}, not a Minigrid action (0..6)"));
        }
        for t in 0..=k {
            let [x, y, d] = self.pose(t);
            if x as u32 >= self.width || y as u32 >= self.height || d > 3 {
                return Err(format!("field poses: state {t} has pose ({x}, {y}, dir {d}) outside the grid"));
            }
        }
        // Every cell must be something the renderer draws: an empty cell or a world object.
        for (c, cell) in self.grids.chunks_exact(3).enumerate() {
            let t = [cell[0], cell[1], cell[2]];
            let ok = t == EMPTY_CELL || matches!(decode_object(t, "cell"), Ok(Some(_)));
            if !ok {
                let (state, at) = (c / (self.grid_bytes() / 3), c % (self.grid_bytes() / 3));
                let (x, y) = (at / self.height as usize, at % self.height as usize);
                return Err(format!(
                    "field grids: state {state} cell ({x}, {y}) holds {t:?}, not an object encoding"
                ));
            }
        }
        for (state, cell) in self.carrying.chunks_exact(3).enumerate() {
            let t = [cell[0], cell[1], cell[2]];
            let ok = t == [0; 3] || matches!(decode_object(t, "carried"), Ok(Some(o)) if o.can_pickup());
            if !ok {
                return Err(format!("field carrying: state {state} holds {t:?}, not a carriable object"));
            }
        }
        if let Some(a) = self.post_action.filter(|&a| a > 6) {
            return Err(format!("field post_action is {a}, not a Minigrid action (0..6)"));
        }
        if self.split != "train" && self.split != "val" {
            return Err(format!("field split is {:?}, expected \"train\" or \"val\"", self.split));
        }
        Ok(())
    }
}

/// The `FileDescriptorSet` of `nlgoals.Episode` (mirrors [`Episode`]).
pub fn episode_descriptor() -> Vec<u8> {
    use Type::*;
    let mut fields = identity_fields();
    fields.extend([
        scalar("mission", 7, String),
        scalar("paraphrase", 8, String),
        scalar("width", 9, Uint32),
        scalar("height", 10, Uint32),
        scalar("max_steps", 11, Uint32),
        scalar("length", 12, Uint32),
        scalar("grids", 13, Bytes),
        scalar("poses", 14, Bytes),
        scalar("carrying", 15, Bytes),
        scalar("actions", 16, Bytes),
        repeated("rewards", 17, Float),
        scalar("success", 18, Bool),
        optional("post_action", 19, Uint32, 0),
        optional("post_reward", 20, Float, 1),
    ]);
    let oneofs = ["_post_action", "_post_reward"]
        .map(|n| OneofDescriptorProto { name: Some(n.into()), ..Default::default() });
    let message = DescriptorProto {
        name: Some("Episode".into()),
        field: fields,
        oneof_decl: oneofs.to_vec(),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file("nlgoals/Episode.proto", "nlgoals", &[], message)] }.encode_to_vec()
}

impl Record for Episode {
    const SCHEMA: &'static str = EPISODE_SCHEMA;
    const FRAME_CHUNKS: FrameChunks = FrameChunks::WithMessage;

    fn descriptor() -> Vec<u8> {
        episode_descriptor()
    }

    fn encode_message(&self, buf: &mut Vec<u8>) -> Result<(), String> {
        self.encode(buf).map_err(|e| format!("episode {} does not encode: {e}", self.index))
    }

    fn decode_message(bytes: &[u8]) -> Result<Self, String> {
        Episode::decode(bytes).map_err(|e| e.to_string())
    }

    fn index(&self) -> u64 {
        self.index
    }

    fn split(&self) -> &str {
        &self.split
    }

    fn task(&self) -> u32 {
        self.task
    }

    fn length(&self) -> u32 {
        self.length
    }

    fn success(&self) -> bool {
        self.success
    }

    fn set_identity(&mut self, index: u64, split: &str, retries: u32) {
        self.index = index;
        split.clone_into(&mut self.split);
        self.retries = retries;
    }

    fn paraphrase(&mut self, rng: &mut NpRandom) {
        self.paraphrase = paraphrase(&self.mission, rng);
    }

    fn validate(&self) -> Result<(), String> {
        Episode::validate(self)
    }
}

#[cfg(test)]
mod descriptor_tests {
    use super::*;

    #[test]
    fn descriptor_decodes_and_names_its_fields() {
        let set = FileDescriptorSet::decode(&episode_descriptor()[..]).unwrap();
        let ep = &set.file[0].message_type[0];
        assert_eq!(ep.field.len(), 20);
        assert_eq!(ep.field[10].json_name(), "maxSteps");
    }
}
