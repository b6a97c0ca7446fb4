//! The BabyAI bot (Minigrid's `BabyAIBot`): a stack of subgoals built from the instruction and
//! re-planned every step from what the agent has seen so far. It makes the same choice as
//! Minigrid's bot at every step; where that bot crashes this one returns a [`BotError`], and where
//! it loops forever this one gives up after [`MAX_REPLAN_ITERATIONS`].
//!
//! [`Bot::replan`] is Minigrid's `replan(action_taken)`. For an expert that follows an env around,
//! use [`BabyAiEnv::bot_action`](crate::babyai::BabyAiEnv::bot_action) and
//! [`BabyAiEnv::solve`](crate::babyai::BabyAiEnv::solve), which call it once per step.

mod search;
mod subgoal;

pub use subgoal::{DescRef, GoReason, OpenReason, Subgoal, Target};

use crate::babyai::instr::{Instr, ObjDesc};
use crate::babyai::BabyAiEnv;
use crate::env::Action;
use crate::object::ObjectType;
use search::{Search, World};
use std::fmt;
use subgoal::{Agent, Memory, Planner};

/// Planning passes one `replan` may take before giving up: Minigrid's bot has no bound and, when a
/// locked door's key cannot be found, keeps pushing subgoals forever. Legitimate plans settle in
/// a handful of passes.
pub const MAX_REPLAN_ITERATIONS: usize = 10_000;

/// Which behaviour the bot follows.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BotMode {
    /// Exactly Minigrid's choices, failures included.
    #[default]
    Faithful,
    /// Minigrid's choices, except where they cannot succeed: an object the agent already holds
    /// counts as picked up (PutNext*Carrying), a key hidden in a box is fetched by opening the box
    /// (KeyInBox), and exploration only heads for a locked door whose key it knows where to find
    /// (the UnlockToUnlock / GoToImpUnlock loops), failing with
    /// [`BotError::NothingToExplore`] where no such door is left.
    Fixed,
}

impl BotMode {
    /// `"faithful"` or `"fixed"`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Faithful => "faithful",
            Self::Fixed => "fixed",
        }
    }

    /// The mode called `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        [Self::Faithful, Self::Fixed].into_iter().find(|m| m.name() == name)
    }
}

/// Why the bot cannot go on. Each variant stands for a failure of Minigrid's bot with the same
/// trigger (an assertion, an exception, or an endless loop).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum BotError {
    /// One of Minigrid's assertions failed; the message says which.
    Assertion(&'static str),
    /// A description the bot must reach matches nothing on the grid (Minigrid asserts; e.g.
    /// KeyInBox, whose key is inside a box).
    NoMatchingObject,
    /// Nothing is left unseen and no door is closed, but the target is still not found (Minigrid:
    /// "nothing left to explore"; e.g. PutNext*Carrying, whose carried object is never a target).
    NothingToExplore,
    /// No cell to drop an object on (Minigrid fails with a `TypeError`).
    NoDropPosition,
    /// A box was toggled, so what it held is gone from the bot's plan (`DisappearedBoxError`).
    DisappearedBox,
    /// Planning did not settle within [`MAX_REPLAN_ITERATIONS`] passes (Minigrid hangs).
    ReplanLimit {
        /// Subgoals on the stack when the bot gave up.
        stack_depth: usize,
    },
}

impl BotError {
    /// A short stable name for the kind of failure (`"assertion"`, `"replan_limit"`, ...).
    pub fn kind(&self) -> &'static str {
        match self {
            Self::Assertion(_) => "assertion",
            Self::NoMatchingObject => "no_matching_object",
            Self::NothingToExplore => "nothing_to_explore",
            Self::NoDropPosition => "no_drop_position",
            Self::DisappearedBox => "disappeared_box",
            Self::ReplanLimit { .. } => "replan_limit",
        }
    }
}

impl fmt::Display for BotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Assertion(m) => write!(f, "bot assertion failed: {m}"),
            Self::NoMatchingObject => {
                write!(f, "no object on the grid matches a description the bot must reach")
            }
            Self::NothingToExplore => write!(f, "nothing left to explore and the target was not found"),
            Self::NoDropPosition => write!(f, "no free cell to drop the carried object on"),
            Self::DisappearedBox => write!(f, "a box was opened; the bot cannot plan around its contents"),
            Self::ReplanLimit { stack_depth } => write!(
                f,
                "replanning did not settle after {MAX_REPLAN_ITERATIONS} passes (stack depth {stack_depth}); \
                 Minigrid's bot loops forever here"
            ),
        }
    }
}

impl std::error::Error for BotError {}

/// Minigrid's `BabyAIBot` for one episode of one env.
#[derive(Clone, Debug)]
pub struct Bot {
    mode: BotMode,
    /// Cells ever seen, indexed like the grid's padded code map.
    seen: Vec<bool>,
    /// Whether the grid's edge is all walls (the searches rely on it, as Minigrid's do).
    walled: bool,
    stack: Vec<Subgoal>,
    keys: Vec<ObjDesc>,
    memory: Memory,
    search: Search,
}

impl Bot {
    /// A bot for the episode `env` has just been reset to (Minigrid: `BabyAIBot(env)`).
    pub fn new(env: &mut BabyAiEnv, mode: BotMode) -> Self {
        let mut bot = Self {
            mode,
            seen: Vec::new(),
            walled: true,
            stack: Vec::new(),
            keys: Vec::new(),
            memory: Memory::default(),
            search: Search::default(),
        };
        bot.restart(env);
        bot
    }

    /// Start over on `env`'s current episode, reusing the buffers.
    pub fn restart(&mut self, env: &mut BabyAiEnv) {
        let n = env.env.view_codes().data().len();
        self.seen.clear();
        self.seen.resize(n, false);
        self.search.resize(n);
        let g = &env.env.grid;
        let (w, h) = (g.width(), g.height());
        let wall = |x: usize, y: usize| g.get_obj(x, y).is_some_and(|o| o.kind == ObjectType::Wall);
        self.walled =
            (0..w).all(|x| wall(x, 0) && wall(x, h - 1)) && (0..h).all(|y| wall(0, y) && wall(w - 1, y));
        self.search.reset_counts();
        self.stack.clear();
        self.keys.clear();
        self.memory =
            Memory { agent_pos: env.env.agent_pos(), carrying: env.env.carrying(), ..Memory::default() };
        push_instr(&mut self.stack, &env.instrs, 0);
    }

    /// The mode the bot was made with.
    pub fn mode(&self) -> BotMode {
        self.mode
    }

    /// The plan, bottom first (the last entry runs next).
    pub fn stack(&self) -> &[Subgoal] {
        &self.stack
    }

    /// Whether the bot has seen cell `(x, y)` this episode.
    pub fn has_seen(&self, env: &BabyAiEnv, x: i64, y: i64) -> bool {
        env.env.grid.fresh_codes().is_some_and(|c| c.in_margin(x, y) && self.seen[c.index(x, y)])
    }

    /// Full breadth-first searches run this episode and the cells they popped (statistics; fewer
    /// than Minigrid's `bfs_counter`, which counts one search per question).
    pub fn search_counts(&self) -> (u64, u64) {
        (self.search.searches, self.search.steps)
    }

    /// Minigrid's `replan(action_taken)`: update what has been seen, adjust the plan to the action
    /// actually taken since the last call (`None`: the bot's own suggestion, or the first call),
    /// and suggest the next action (`Done` once the plan is empty).
    pub fn replan(&mut self, env: &mut BabyAiEnv, action_taken: Option<Action>) -> Result<Action, BotError> {
        if env.env.view_codes().data().len() != self.seen.len() {
            return Err(BotError::Assertion("the env was reset without restarting the bot"));
        }
        if !self.walled {
            return Err(BotError::Assertion("the grid is not walled in"));
        }
        let (pitch, pad) =
            (env.env.grid.code_padding() * 2 + env.env.grid.width(), env.env.grid.code_padding());
        let seen = &mut self.seen;
        env.env.for_each_seen(|x, y| seen[(y as usize + pad) * pitch + x as usize + pad] = true);
        self.search.begin();
        if action_taken == Some(Action::Toggle) && self.memory.fwd_kind == Some(ObjectType::Box) {
            // In fixed mode the bot opens boxes itself, on purpose.
            if !(self.mode == BotMode::Fixed && self.memory.suggested == Some(Action::Toggle)) {
                return Err(BotError::DisappearedBox);
            }
        }
        let level: &BabyAiEnv = env;
        let e = &level.env;
        let agent = Agent {
            pos: e.agent_pos(),
            dir: e.dir_vec(),
            right: e.right_vec(),
            fwd: e.front_pos(),
            carrying: e.carrying(),
        };
        let codes = e.grid.fresh_codes().expect("the view just refreshed the codes");
        let world = World { grid: &e.grid, codes, seen: &self.seen, pos: agent.pos, dir: agent.dir };
        let mut planner = Planner {
            world,
            agent,
            level,
            memory: &self.memory,
            mode: self.mode,
            stack: &mut self.stack,
            keys: &mut self.keys,
            search: &mut self.search,
        };
        if let Some(&top) = planner.stack.last() {
            planner.after_action(top, action_taken)?;
        }
        while planner.stack.last().is_some_and(Subgoal::is_exploratory) {
            planner.stack.pop();
        }
        let mut suggested = Action::Done;
        let mut passes = 0;
        // Fixed mode: an empty plan while the episode goes on (no done action to give) means the
        // instruction was not met, e.g. a drop on the first step that the verifier did not count.
        let mut may_retry = self.mode == BotMode::Fixed && !level.options().done_actions;
        loop {
            let Some(&top) = planner.stack.last() else {
                if std::mem::take(&mut may_retry) {
                    push_instr(planner.stack, &level.instrs, 0);
                    continue;
                }
                break;
            };
            passes += 1;
            if passes > MAX_REPLAN_ITERATIONS {
                return Err(BotError::ReplanLimit { stack_depth: planner.stack.len() });
            }
            if let Some(a) = planner.before_action(top)? {
                suggested = a;
                break;
            }
        }
        let fwd = world.cell(agent.fwd);
        self.memory.agent_pos = agent.pos;
        self.memory.carrying = agent.carrying;
        if let Some(d) = fwd.filter(|o| o.kind == ObjectType::Door) {
            self.memory.fwd_door_was_open = Some(d.is_open);
        }
        self.memory.fwd_kind = fwd.map(|o| o.kind);
        self.memory.suggested = Some(suggested);
        Ok(suggested)
    }
}

/// Minigrid's `_process_instr`: push the subgoals of `instr` (the last pushed runs first); `base`
/// numbers the descriptions like [`Instr::desc`].
fn push_instr(stack: &mut Vec<Subgoal>, instr: &Instr, base: usize) {
    let go = |k: usize, r: GoReason| Subgoal::GoNextTo(Target::Desc(DescRef::Instr(k)), r);
    match instr {
        Instr::GoTo { .. } => stack.push(go(base, GoReason::Plain)),
        Instr::Open { .. } => stack.extend([Subgoal::Open(OpenReason::Plain), go(base, GoReason::Open)]),
        // Dropping afterwards keeps the hands free for what comes next.
        Instr::Pickup { .. } => stack.extend([Subgoal::Drop, Subgoal::Pickup, go(base, GoReason::Plain)]),
        Instr::PutNext { .. } => stack.extend([
            Subgoal::Drop,
            go(base + 1, GoReason::PutNext),
            Subgoal::Pickup,
            go(base, GoReason::Plain),
        ]),
        Instr::And(a, b, ..) | Instr::Before(a, b, ..) => {
            push_instr(stack, b, base + a.num_descs());
            push_instr(stack, a, base);
        }
        Instr::After(a, b, ..) => {
            push_instr(stack, a, base);
            push_instr(stack, b, base + a.num_descs());
        }
    }
}

/// A bot following one env, replanning once per step whether or not its advice is taken.
#[derive(Clone, Debug)]
pub(crate) struct Advisor {
    bot: Bot,
    /// Whether the bot follows the current episode.
    active: bool,
    /// A replan owed for the current state, with the action that led to it.
    owed: Option<Option<Action>>,
    /// The latest suggestion, or why the bot stopped.
    latest: Result<Action, BotError>,
}

impl Advisor {
    /// An inactive advisor for `env`'s level.
    pub fn new(env: &mut BabyAiEnv, mode: BotMode) -> Self {
        Self { bot: Bot::new(env, mode), active: false, owed: None, latest: Ok(Action::Done) }
    }

    /// The mode bots are started in.
    pub fn mode(&self) -> BotMode {
        self.bot.mode
    }

    /// Start bots in `mode` from now on (the current one is dropped).
    pub fn set_mode(&mut self, mode: BotMode) {
        self.bot.mode = mode;
        self.active = false;
    }

    /// Stop following (the env was reset); the next query starts a fresh bot.
    pub fn deactivate(&mut self) {
        self.active = false;
    }

    fn catch_up(&mut self, env: &mut BabyAiEnv) {
        if let Some(taken) = self.owed.take() {
            if self.latest.is_ok() {
                self.latest = self.bot.replan(env, taken);
            }
        }
    }

    /// Called before `env` takes `action`.
    pub fn before_step(&mut self, env: &mut BabyAiEnv, action: Action) {
        if self.active {
            self.catch_up(env);
            self.owed = Some(Some(action));
        }
    }

    /// The bot's action for `env`'s current state.
    pub fn action(&mut self, env: &mut BabyAiEnv) -> Result<Action, BotError> {
        if !self.active {
            self.bot.restart(env);
            self.active = true;
            self.owed = Some(None);
            self.latest = Ok(Action::Done);
        }
        self.catch_up(env);
        self.latest.clone()
    }

    /// The bot being used, if it follows the current episode.
    pub fn bot(&self) -> Option<&Bot> {
        self.active.then_some(&self.bot)
    }
}
