//! BabyAI: rooms, the Baby Language and its verifier, and every registered level, generating the
//! same world as Minigrid for the same seed.

pub mod bot;
pub mod confound;
pub mod instr;
pub mod levels;
pub mod region;
pub mod roomgrid;
pub mod vec_env;

use crate::env::{Action, EnvConfig, EnvError, GridEnv, StepOutcome};
use crate::grid::Grid;
use bot::{Advisor, Bot, BotError, BotMode};
use confound::Confound;
use instr::{Instr, Scene, Status, VerifyCtx};
use levels::{gen_mission, goal_of, validate_instrs, LevelConfig, LevelKind, PersistentState};
use nprandom::NpRandom;
use roomgrid::Gen;

/// Generation attempts after which `reset` gives up (Minigrid would loop forever).
pub const MAX_ATTEMPTS: u32 = 100_000;

/// Options a level is created with (Minigrid's constructor keyword arguments).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LevelOptions {
    /// Fix the step limit instead of the level's own rule.
    pub max_steps: Option<u32>,
    /// Egocentric view side.
    pub agent_view_size: usize,
    /// Minigrid's `BABYAI_DONE_ACTIONS` verifier mode, explicitly.
    pub done_actions: bool,
    /// A spurious correlation imposed at generation (empty: Minigrid's levels unchanged).
    pub confound: Confound,
}

impl Default for LevelOptions {
    fn default() -> Self {
        Self { max_steps: None, agent_view_size: 7, done_actions: false, confound: Confound::default() }
    }
}

/// Scene for description matching: the agent's room comes from the level's layout.
pub(crate) fn scene_of<'a>(env: &'a GridEnv, c: &LevelConfig) -> Scene<'a> {
    let rs = c.room_size;
    let (x, y) = env.agent_pos();
    let i = (x / (rs - 1)).min(c.num_cols as i64 - 1);
    let j = (y / (rs - 1)).min(c.num_rows as i64 - 1);
    Scene {
        grid: &env.grid,
        agent_pos: (x, y),
        agent_dir: env.agent_dir(),
        agent_room: ((i * (rs - 1), j * (rs - 1)), rs),
    }
}

/// A BabyAI level (Minigrid's `RoomGridLevel`): generation on reset, verifier on step.
#[derive(Clone, Debug)]
pub struct BabyAiEnv {
    /// The world, the agent and the env's random stream.
    pub env: GridEnv,
    /// The level being played.
    pub config: LevelConfig,
    /// The current instruction.
    pub instrs: Instr,
    options: LevelOptions,
    persistent: PersistentState,
    spare: Option<Grid>,
    /// Rejected generation attempts during the last reset (Minigrid prints one line per attempt).
    pub rejections: u32,
    /// The bot following this env, once asked for advice.
    advisor: Option<Box<Advisor>>,
}

/// An episode driven by the bot ([`BabyAiEnv::solve`]).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Solution {
    /// The actions taken.
    pub actions: Vec<Action>,
    /// The reward of each action.
    pub rewards: Vec<f64>,
    /// The episode ended by success or failure.
    pub terminated: bool,
    /// The episode hit its step limit.
    pub truncated: bool,
    /// Why the bot stopped before the episode ended.
    pub error: Option<BotError>,
}

impl Solution {
    /// Whether the mission was accomplished (terminated with a positive reward).
    pub fn success(&self) -> bool {
        self.terminated && self.rewards.last().is_some_and(|&r| r > 0.0)
    }
}

impl BabyAiEnv {
    /// A level, not yet reset.
    pub fn new(config: LevelConfig, options: LevelOptions) -> Result<Self, EnvError> {
        let grid = Grid::new(3, 3)?;
        let cfg =
            EnvConfig { max_steps: 1, agent_view_size: options.agent_view_size, see_through_walls: false };
        let env = GridEnv::new(grid, (1, 1), 0, None, cfg, "")?;
        if options.max_steps == Some(0) {
            return Err(EnvError::InvalidArgument { name: "max_steps", reason: "must be >= 1".into() });
        }
        let placeholder = instr::Instr::goto(instr::ObjDesc::new(None, None, None));
        Ok(Self {
            env,
            config,
            instrs: placeholder,
            options,
            persistent: PersistentState::default(),
            spare: Some(Grid::new(3, 3)?),
            rejections: 0,
            advisor: None,
        })
    }

    /// What the level remembers across episodes: LevelGen's never-cleared `locked_room`.
    pub fn memory(&self) -> Option<(usize, usize)> {
        self.persistent.locked_room
    }

    /// Forget [`BabyAiEnv::memory`], as a fresh env.
    pub fn clear_memory(&mut self) {
        self.persistent.locked_room = None;
    }

    /// Restore [`BabyAiEnv::memory`] (for pickling); a room outside this level's room grid is an
    /// error (generation would index past the grid).
    pub fn set_memory(&mut self, locked_room: Option<(usize, usize)>) -> Result<(), EnvError> {
        let (cols, rows) = (self.config.num_cols, self.config.num_rows);
        if let Some((i, j)) = locked_room.filter(|&(i, j)| i >= cols || j >= rows) {
            return Err(EnvError::InvalidArgument {
                name: "level_memory",
                reason: format!("room ({i}, {j}) is outside this level's {cols}x{rows} room grid"),
            });
        }
        self.persistent.locked_room = locked_room;
        Ok(())
    }

    /// The options the level was created with.
    pub fn options(&self) -> &LevelOptions {
        &self.options
    }

    /// Reseed (gymnasium semantics: `Some(seed)` restarts the stream, `None` continues it), then
    /// generate a level exactly as Minigrid would. `obs_out` (`V x V x 3`) receives the observation
    /// Minigrid's `reset` returns, which for PutNext*Carrying predates the object being picked up.
    /// Errors only if generation keeps failing ([`MAX_ATTEMPTS`] rejected attempts in a row), which
    /// a contradictory confound can cause; stock levels never get near it.
    pub fn reset(&mut self, seed: Option<&[u32]>, obs_out: Option<&mut [u8]>) -> Result<(), EnvError> {
        if let Some(words) = seed {
            self.env.rng = NpRandom::from_seed_words(words);
        }
        if let Some(a) = &mut self.advisor {
            a.deactivate();
        }
        let c = &self.config;
        let unblocking = matches!(&c.kind, LevelKind::LevelGen(p) if p.unblocking);
        self.rejections = 0;
        let mut grid = self.spare.take().unwrap_or_else(|| Grid::new(3, 3).expect("3x3"));
        let (grid, pos, dir, mut instr) = loop {
            let confound = &self.options.confound;
            let mut g = Gen::new(grid, c.room_size, c.num_rows, c.num_cols, &mut self.env.rng, confound);
            let attempt = gen_mission(&mut g, &c.kind, &mut self.persistent)
                .and_then(|i| {
                    let goal = if confound.decorrelate { goal_of(&g, &c.kind) } else { None };
                    confound.decorrelate_scene(&mut g.grid, goal.as_ref())?;
                    confound.check_placements(&g.grid, c.room_size, goal.as_ref()).map(|_| i)
                })
                .and_then(|mut i| validate_instrs(&g, &mut i, unblocking).map(|_| i));
            match attempt {
                Ok(i) => break (g.grid, g.agent_pos, g.agent_dir, i),
                Err(e) => {
                    self.rejections += 1;
                    if self.rejections >= MAX_ATTEMPTS {
                        self.spare = Some(g.grid);
                        return Err(EnvError::InvalidArgument {
                            name: "level",
                            reason: format!(
                                "{}: generation failed {MAX_ATTEMPTS} times in a row (last: {e}); is the confound satisfiable?",
                                c.id
                            ),
                        });
                    }
                    grid = g.grid;
                }
            }
        };
        let old = self.env.install(grid, pos, dir).expect("generated agent pose is valid");
        self.spare = Some(old);
        let scene = scene_of(&self.env, &self.config);
        let mission = instr.surface(&scene).expect("generated instructions match objects");
        instr.reset_verifier(&scene);
        self.instrs = instr;
        self.env.mission = mission;
        let max_steps = self.options.max_steps.or(c.max_steps).unwrap_or_else(|| {
            let rs = c.room_size as u32;
            self.instrs.num_navs() * rs * rs * (c.num_rows * c.num_cols) as u32
        });
        self.env.set_max_steps(max_steps).expect("max_steps >= 1");
        if let Some(out) = obs_out {
            self.env.observe_into(out);
        }
        if let Some(id) = self.persistent.carry_after_reset.take() {
            // PutNext*Carrying: after reset the object leaves the floor for the agent's hands; its
            // positions stay stale, and the verifier was reset before (Minigrid).
            let (x, y) = self.env.grid.obj(id).init_pos.expect("placed object");
            self.env.grid.set(x as usize, y as usize, None);
            self.env.force_carrying(Some(id));
        }
        Ok(())
    }

    /// One step: Minigrid's step, then object positions refreshed after a drop, then the verifier.
    pub fn step(&mut self, action: Action) -> Result<StepOutcome, EnvError> {
        if let Some(mut a) = self.advisor.take() {
            // The bot replans on every state it follows, whether its advice was taken or not.
            a.before_step(self, action);
            self.advisor = Some(a);
        }
        let mut out = self.env.step(action)?;
        if action == Action::Drop {
            self.instrs.update_objs_poss(&scene_of(&self.env, &self.config));
        }
        let ctx = VerifyCtx {
            grid: &self.env.grid,
            front: self.env.front_pos(),
            carrying: self.env.carrying(),
            done_actions: self.options.done_actions,
        };
        match self.instrs.verify(action, &ctx) {
            Some(Status::Success) => {
                out.terminated = true;
                out.reward = self.env.success_reward();
            }
            Some(Status::Failure) => {
                out.terminated = true;
                out.reward = 0.0;
            }
            _ => {}
        }
        Ok(out)
    }

    /// The BabyAI bot's action for the current state (for DAgger-style relabelling). The first
    /// call of an episode starts a bot; from then on it replans on every step, with the action
    /// actually taken, exactly as Minigrid's bot does when `replan(action_taken)` is called each
    /// step. Once the bot fails it keeps returning that error until the next reset.
    pub fn bot_action(&mut self) -> Result<Action, BotError> {
        let mut a = self.advisor.take().unwrap_or_else(|| Box::new(Advisor::new(self, BotMode::Faithful)));
        let r = a.action(self);
        self.advisor = Some(a);
        r
    }

    /// The mode of the bot behind [`BabyAiEnv::bot_action`] (faithful unless set).
    pub fn bot_mode(&self) -> BotMode {
        self.advisor.as_ref().map_or(BotMode::Faithful, |a| a.mode())
    }

    /// Use a bot in `mode` from the next [`BabyAiEnv::bot_action`] on; a bot following the current
    /// episode is dropped (the new one starts from what it sees then).
    pub fn set_bot_mode(&mut self, mode: BotMode) {
        match &mut self.advisor {
            Some(a) => a.set_mode(mode),
            None => self.advisor = Some(Box::new(Advisor::new(self, mode))),
        }
    }

    /// The bot following the current episode, if [`BabyAiEnv::bot_action`] was called in it.
    pub fn bot(&self) -> Option<&Bot> {
        self.advisor.as_ref().and_then(|a| a.bot())
    }

    /// Play the bot's actions until the episode terminates or is truncated, or the bot fails
    /// (never loops: episodes are bounded by `max_steps` and each replan by
    /// [`bot::MAX_REPLAN_ITERATIONS`]). The env is left in the final state.
    pub fn solve(&mut self) -> Result<Solution, EnvError> {
        let mut s = Solution::default();
        loop {
            let action = match self.bot_action() {
                Ok(a) => a,
                Err(e) => {
                    s.error = Some(e);
                    return Ok(s);
                }
            };
            let out = self.step(action)?;
            s.actions.push(action);
            s.rewards.push(out.reward);
            if out.terminated || out.truncated {
                (s.terminated, s.truncated) = (out.terminated, out.truncated);
                return Ok(s);
            }
        }
    }
}
