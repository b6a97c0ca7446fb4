//! One recorded episode and its deterministic little-endian byte encoding.
//!
//! Step convention: an episode of `k` actions stores `k + 1` states, `states[t]` being the world
//! before `actions[t]` and `states[k]` the final (goal) state; `rewards[t]` is the reward of
//! `actions[t]`. (The thesis' reference stored `k + 1` frames with a `k + 1`-th "post-success"
//! action, the bot's `done`; a loader can append that.)

/// The symbolic state needed to re-render one step exactly.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct State {
    /// Minigrid's full grid encoding, `width x height x 3`, laid out `[x][y][channel]`.
    pub encoding: Vec<u8>,
    /// Agent position.
    pub agent_pos: (u8, u8),
    /// Agent direction (0 = east, 1 = south, 2 = west, 3 = north).
    pub agent_dir: u8,
    /// The carried object as `(type, colour, state)`, `(0, 0, 0)` if nothing.
    pub carrying: [u8; 3],
}

/// A bot demonstration.
#[derive(Clone, Debug, PartialEq)]
pub struct Episode {
    /// Index of the episode's task in the dataset's task list.
    pub task: u32,
    /// The env seed that produced this episode.
    pub seed: u64,
    /// Attempts discarded before it (the bot failed or the episode did not succeed).
    pub retries: u32,
    /// The instruction.
    pub mission: String,
    /// Grid width and height.
    pub size: (u8, u8),
    /// `len() + 1` states (see the module docs).
    pub states: Vec<State>,
    /// Actions taken (0..6).
    pub actions: Vec<u8>,
    /// Reward of each action.
    pub rewards: Vec<f32>,
    /// Whether the mission was accomplished.
    pub success: bool,
}

/// Magic and version at the start of every encoded episode.
pub const EPISODE_MAGIC: [u8; 4] = *b"NLE1";

impl Episode {
    /// Number of actions.
    pub fn len(&self) -> usize {
        self.actions.len()
    }

    /// Whether no action was taken.
    pub fn is_empty(&self) -> bool {
        self.actions.is_empty()
    }

    /// The encoding: magic, task u32, seed u64, retries u32, success u8, width u8, height u8,
    /// mission (u32 length + UTF-8), k u32, then per state (k + 1): x, y, dir, carried triple,
    /// encoding (`width * height * 3`); then k actions (u8) and k rewards (f32).
    pub fn to_bytes(&self) -> Vec<u8> {
        let (w, h) = (self.size.0 as usize, self.size.1 as usize);
        let mut out = Vec::with_capacity(
            32 + self.mission.len() + self.states.len() * (6 + w * h * 3) + self.len() * 5,
        );
        out.extend_from_slice(&EPISODE_MAGIC);
        out.extend_from_slice(&self.task.to_le_bytes());
        out.extend_from_slice(&self.seed.to_le_bytes());
        out.extend_from_slice(&self.retries.to_le_bytes());
        out.extend_from_slice(&[self.success as u8, self.size.0, self.size.1]);
        out.extend_from_slice(&(self.mission.len() as u32).to_le_bytes());
        out.extend_from_slice(self.mission.as_bytes());
        out.extend_from_slice(&(self.len() as u32).to_le_bytes());
        for s in &self.states {
            out.extend_from_slice(&[s.agent_pos.0, s.agent_pos.1, s.agent_dir]);
            out.extend_from_slice(&s.carrying);
            out.extend_from_slice(&s.encoding);
        }
        out.extend_from_slice(&self.actions);
        for r in &self.rewards {
            out.extend_from_slice(&r.to_le_bytes());
        }
        out
    }

    /// Decode [`Episode::to_bytes`]; errors say what is wrong and at which byte offset.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let mut r = Reader { bytes, at: 0 };
        if r.take(4)? != EPISODE_MAGIC {
            return Err("not an episode record (bad magic) at offset 0".into());
        }
        let task = r.u32()?;
        let seed = u64::from_le_bytes(r.take(8)?.try_into().expect("8 bytes"));
        let retries = r.u32()?;
        let [success, w, h] = r.take(3)?.try_into().expect("3 bytes");
        if success > 1 {
            return Err(format!("success flag {success} is not 0 or 1 at offset {}", r.at - 3));
        }
        let n = r.u32()? as usize;
        let mission = std::str::from_utf8(r.take(n)?)
            .map_err(|e| format!("mission is not UTF-8 ({e}) at offset {}", r.at - n))?
            .to_string();
        let k = r.u32()? as usize;
        let cells = w as usize * h as usize * 3;
        let mut states = Vec::with_capacity(k + 1);
        for _ in 0..=k {
            let head = r.take(6)?;
            states.push(State {
                agent_pos: (head[0], head[1]),
                agent_dir: head[2],
                carrying: [head[3], head[4], head[5]],
                encoding: r.take(cells)?.to_vec(),
            });
        }
        let actions = r.take(k)?.to_vec();
        let rewards = (0..k)
            .map(|_| r.take(4).map(|b| f32::from_le_bytes(b.try_into().expect("4 bytes"))))
            .collect::<Result<_, _>>()?;
        if r.at != bytes.len() {
            return Err(format!(
                "{} trailing bytes after the episode at offset {}",
                bytes.len() - r.at,
                r.at
            ));
        }
        Ok(Self {
            task,
            seed,
            retries,
            mission,
            size: (w, h),
            states,
            actions,
            rewards,
            success: success == 1,
        })
    }
}

struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> Result<&'a [u8], String> {
        let end = self.at.checked_add(n).filter(|&e| e <= self.bytes.len()).ok_or_else(|| {
            format!(
                "episode record truncated: needed {n} bytes at offset {}, {} left",
                self.at,
                self.bytes.len() - self.at
            )
        })?;
        let s = &self.bytes[self.at..end];
        self.at = end;
        Ok(s)
    }

    fn u32(&mut self) -> Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().expect("4 bytes")))
    }
}
