//! CALVIN's evaluation starts: the 192 symbolic start states of its long-horizon chains, a
//! sampler of physical layouts like CALVIN's for them (play uses it, [`crate::play::PlayConfig`]),
//! the CSV fixture of CALVIN's exact starts and 1000 chains (`tests/data/`, written by
//! `tests/data/make_calvin_eval_starts.py` from `nlgoals.eval.chains`), and the first-task run
//! CALVIN's evaluation does (the expert from the start for at most [`EP_LEN`] steps, the oracle
//! judging after every step).
//!
//! A physical layout: the arm at its rest pose; the door at 0.28 if "left" (else 0), the drawer at
//! 0.22 if open, the button up, the switch at 0.088 if the bulb is on; blocks in a slider
//! compartment at that compartment's spot, blocks on the table at CALVIN's two fixed spots (in a
//! random order), every block's yaw uniform in π/2 ± π/8, roll and pitch 0. CALVIN draws the spot
//! order and the yaws from a legacy `RandomState` seeded with an FNV hash of the state; the
//! sampler here draws them from the caller's [`NpRandom`], so its layouts are CALVIN's in kind, not
//! bit for bit (the fixture has CALVIN's own).

use crate::env::{Action, TabletopEnv, ROBOT_OBS, SCENE_OBS};
use crate::expert::{Expert, ExpertError};
use crate::oracle::Task;
use crate::scene::Block;
use nprandom::NpRandom;
use std::f64::consts::PI;

/// Where a block is in a start state (CALVIN's symbolic values).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum BlockPlace {
    /// On the table, at one of the two fixed spots.
    Table,
    /// In the right slider compartment (`slider_right`).
    SliderRight,
    /// In the left slider compartment (`slider_left`).
    SliderLeft,
}

impl BlockPlace {
    /// In CALVIN's enumeration order.
    pub const ALL: [BlockPlace; 3] = [BlockPlace::Table, BlockPlace::SliderRight, BlockPlace::SliderLeft];

    /// CALVIN's name.
    pub fn name(self) -> &'static str {
        match self {
            BlockPlace::Table => "table",
            BlockPlace::SliderRight => "slider_right",
            BlockPlace::SliderLeft => "slider_left",
        }
    }
}

/// One of CALVIN's symbolic start states (`grasped` is always 0 at a start).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct SymbolicState {
    /// The LED is on.
    pub led: bool,
    /// The bulb is on (and the switch up).
    pub lightbulb: bool,
    /// The sliding door is on the left (`slider: "left"`), else on the right.
    pub slider_left: bool,
    /// The drawer is open.
    pub drawer_open: bool,
    /// Each block's place, in [`Block::ALL`] order.
    pub blocks: [BlockPlace; 3],
}

/// CALVIN's 192 start states in its order (the product of the values, `led` outermost, the pink
/// block innermost; one or two blocks on the table, at most one per compartment): a state's
/// position is its index, the seed of its chains.
pub fn symbolic_start_states() -> Vec<SymbolicState> {
    let mut states = Vec::with_capacity(192);
    for bits in 0..16u32 {
        let flag = |k: u32| bits >> (3 - k) & 1 == 1;
        for r in BlockPlace::ALL {
            for b in BlockPlace::ALL {
                for p in BlockPlace::ALL {
                    let blocks = [r, b, p];
                    let count = |place| blocks.iter().filter(|&&x| x == place).count();
                    if (1..=2).contains(&count(BlockPlace::Table))
                        && count(BlockPlace::SliderRight) < 2
                        && count(BlockPlace::SliderLeft) < 2
                    {
                        states.push(SymbolicState {
                            led: flag(0),
                            lightbulb: flag(1),
                            slider_left: flag(2),
                            drawer_open: flag(3),
                            blocks,
                        });
                    }
                }
            }
        }
    }
    states
}

/// CALVIN's two table spots (block centres, m).
pub const TABLE_SPOTS: [[f64; 3]; 2] =
    [[5.00000896e-02, -1.20000177e-01, 4.59990009e-01], [2.29995412e-01, -1.19995140e-01, 4.59990010e-01]];
/// CALVIN's spot in the left slider compartment.
pub const SLIDER_LEFT_SPOT: [f64; 3] = [-2.40851662e-01, 9.24044687e-02, 4.60990009e-01];
/// CALVIN's spot in the right slider compartment.
pub const SLIDER_RIGHT_SPOT: [f64; 3] = [7.03416330e-02, 9.24044687e-02, 4.60990009e-01];
/// Each block's yaw is uniform in this range (π/2 ± π/8).
pub const YAW_RANGE: [f64; 2] = [PI / 2.0 - PI / 8.0, PI / 2.0 + PI / 8.0];
/// Joint values: the door on the left, the drawer open, the switch up (bulb on).
pub const SLIDE_LEFT: f64 = 0.28;
/// The drawer's open joint value.
pub const DRAWER_OPEN: f64 = 0.22;
/// The switch's joint value with the bulb on.
pub const SWITCH_ON: f64 = 0.088;

/// A scene_obs for `state` laid out as CALVIN does, the table spots' order and the yaws drawn from
/// `rng`: first whether to swap the two spots, then the yaws of red, blue and pink. On the table
/// red takes the first spot, blue the second if red is on the table (else the first), pink the
/// second, as CALVIN's `get_env_state_for_initial_condition`.
pub fn sample_scene_obs(state: &SymbolicState, rng: &mut NpRandom) -> [f64; SCENE_OBS] {
    let mut spots = TABLE_SPOTS;
    if rng.uniform(0.0, 1.0) < 0.5 {
        spots.swap(0, 1);
    }
    let mut scene = [0.0; SCENE_OBS];
    scene[0] = if state.slider_left { SLIDE_LEFT } else { 0.0 };
    scene[1] = if state.drawer_open { DRAWER_OPEN } else { 0.0 };
    scene[3] = if state.lightbulb { SWITCH_ON } else { 0.0 };
    scene[4] = f64::from(u8::from(state.lightbulb));
    scene[5] = f64::from(u8::from(state.led));
    let red_on_table = state.blocks[0] == BlockPlace::Table;
    for b in Block::ALL {
        let k = 6 + 6 * b.index();
        let pos = match state.blocks[b.index()] {
            BlockPlace::SliderLeft => SLIDER_LEFT_SPOT,
            BlockPlace::SliderRight => SLIDER_RIGHT_SPOT,
            BlockPlace::Table => match b {
                Block::Red => spots[0],
                Block::Blue => spots[usize::from(red_on_table)],
                Block::Pink => spots[1],
            },
        };
        scene[k..k + 3].copy_from_slice(&pos);
        scene[k + 5] = rng.uniform(YAW_RANGE[0], YAW_RANGE[1]);
    }
    scene
}

/// A layout like CALVIN's evaluation starts: one of the 192 symbolic states, uniformly, laid out
/// by [`sample_scene_obs`]. Returns the state's index (in [`symbolic_start_states`]) and the
/// scene_obs.
pub fn sample_eval_start(rng: &mut NpRandom) -> (usize, [f64; SCENE_OBS]) {
    let states = symbolic_start_states();
    let i = rng.rand_index(states.len());
    (i, sample_scene_obs(&states[i], rng))
}

/// One of CALVIN's exact evaluation starts (a row of `tests/data/calvin_eval_starts.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct EvalStart {
    /// The symbolic state.
    pub state: SymbolicState,
    /// CALVIN's robot_obs (the arm at rest).
    pub robot_obs: [f64; ROBOT_OBS],
    /// CALVIN's scene_obs for the state.
    pub scene_obs: [f64; SCENE_OBS],
}

/// One of CALVIN's evaluation chains (a row of `tests/data/calvin_eval_chains.csv`).
#[derive(Clone, Debug, PartialEq)]
pub struct EvalChain {
    /// Index of its start in the starts file.
    pub start: usize,
    /// The five tasks.
    pub tasks: [Task; 5],
}

fn data_rows(csv: &str) -> impl Iterator<Item = (usize, Vec<&str>)> {
    csv.lines()
        .enumerate()
        .skip(1)
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(n, l)| (n + 1, l.split(',').collect()))
}

/// Parse `calvin_eval_starts.csv` (a header, then per start: index, led, lightbulb, slider,
/// drawer, the three blocks' places, robot_obs (15), scene_obs (24)). Rows must come in index order.
pub fn parse_starts(csv: &str) -> Result<Vec<EvalStart>, String> {
    let mut out = Vec::new();
    for (line, f) in data_rows(csv) {
        let bad = |what: &str| format!("calvin_eval_starts line {line}: {what}");
        if f.len() != 8 + ROBOT_OBS + SCENE_OBS {
            return Err(bad(&format!("{} fields", f.len())));
        }
        if f[0].parse::<usize>().ok() != Some(out.len()) {
            return Err(bad("start index out of order"));
        }
        let flag = |s: &str| match s {
            "0" => Ok(false),
            "1" => Ok(true),
            _ => Err(bad(&format!("flag {s:?}"))),
        };
        let place = |s: &str| BlockPlace::ALL.into_iter().find(|p| p.name() == s).ok_or_else(|| bad(s));
        let slider_left = match f[3] {
            "left" => true,
            "right" => false,
            s => return Err(bad(&format!("slider {s:?}"))),
        };
        let drawer_open = match f[4] {
            "open" => true,
            "closed" => false,
            s => return Err(bad(&format!("drawer {s:?}"))),
        };
        let state = SymbolicState {
            led: flag(f[1])?,
            lightbulb: flag(f[2])?,
            slider_left,
            drawer_open,
            blocks: [place(f[5])?, place(f[6])?, place(f[7])?],
        };
        let numbers: Vec<f64> = f[8..]
            .iter()
            .map(|s| s.parse::<f64>().map_err(|e| bad(&format!("{s:?}: {e}"))))
            .collect::<Result<_, _>>()?;
        let mut robot_obs = [0.0; ROBOT_OBS];
        let mut scene_obs = [0.0; SCENE_OBS];
        robot_obs.copy_from_slice(&numbers[..ROBOT_OBS]);
        scene_obs.copy_from_slice(&numbers[ROBOT_OBS..]);
        out.push(EvalStart { state, robot_obs, scene_obs });
    }
    Ok(out)
}

/// Parse `calvin_eval_chains.csv` (a header, then per chain: index, start index, five task names).
pub fn parse_chains(csv: &str) -> Result<Vec<EvalChain>, String> {
    let mut out = Vec::new();
    for (line, f) in data_rows(csv) {
        let bad = |what: &str| format!("calvin_eval_chains line {line}: {what}");
        if f.len() != 7 {
            return Err(bad(&format!("{} fields", f.len())));
        }
        let start = f[1].parse::<usize>().map_err(|e| bad(&e.to_string()))?;
        let mut tasks = [Task::TurnOnLed; 5];
        for (t, name) in tasks.iter_mut().zip(&f[2..]) {
            *t = Task::from_name(name).ok_or_else(|| bad(&format!("unknown task {name:?}")))?;
        }
        out.push(EvalChain { start, tasks });
    }
    Ok(out)
}

/// Steps CALVIN's evaluation gives each subtask.
pub const EP_LEN: usize = 360;

/// How a first task went.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The oracle reported the task after this many steps.
    Solved(usize),
    /// Not within [`EP_LEN`] steps.
    Failed,
    /// The expert refused to start (its precondition).
    Refused(ExpertError),
}

/// CALVIN's evaluation of one subtask with the scripted expert: reset to (`robot_obs`,
/// `scene_obs`), plan `task` from there, follow the plan (then hold still, gripper open) for at
/// most [`EP_LEN`] steps, asking the oracle after each whether `task` is done since the start
/// (as `tests/test_chains.py`'s `run_expert`).
pub fn run_first_task(
    env: &mut TabletopEnv,
    robot_obs: &[f64; ROBOT_OBS],
    scene_obs: &[f64; SCENE_OBS],
    task: Task,
) -> Outcome {
    let obs = env.reset_to_state(robot_obs, scene_obs).expect("a finite start");
    let start = env.scene_info();
    let mut expert = match Expert::new(task, &obs, &start) {
        Ok(e) => e,
        Err(e) => return Outcome::Refused(e),
    };
    let mut obs = obs;
    for k in 1..=EP_LEN {
        let action = expert.act(&obs).unwrap_or(Action::Relative([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]));
        obs = env.step(&action).expect("expert actions are finite");
        if task.check(&start, &env.scene_info()) {
            return Outcome::Solved(k);
        }
    }
    Outcome::Failed
}
