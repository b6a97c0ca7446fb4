//! The BabyAI levels: `make`, `level_ids`, `solve_seeds` and the keyword arguments every level
//! constructor shares (the level, its options, the confound, the bot mode).

use crate::args::Int;
use crate::confound::confound_from_pairs;
use crate::error::env_err;
use crate::grid_env::PyGridEnv;
use crate::pools::pool;
use crate::rng::{seed_u128, seed_words};
use gridworld::babyai::bot::{BotError as CoreBotError, BotMode};
use gridworld::babyai::confound::{Confound, Decorrelation};
use gridworld::babyai::levels::{all_levels, level_config, LevelConfig, Origin};
use gridworld::babyai::{BabyAiEnv, LevelOptions, Solution};
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A bot mode from its name.
pub fn parse_bot_mode(mode: &str) -> PyResult<BotMode> {
    BotMode::from_name(mode)
        .ok_or_else(|| PyValueError::new_err(format!("bot_mode must be 'faithful' or 'fixed', got {mode:?}")))
}

/// Create a BabyAI level by its Minigrid id (e.g. `"BabyAI-GoToLocal-v0"`), reset with `seed`.
#[pyfunction]
#[pyo3(signature = (level_id, seed=None, max_steps=None, agent_view_size=Int::of(7), done_actions=false,
                    confound=None, decorrelate=false, decorrelation="recolour"))]
#[allow(clippy::too_many_arguments)]
pub fn make(
    py: Python<'_>,
    level_id: &str,
    seed: Option<&Bound<'_, PyAny>>,
    max_steps: Option<Int>,
    agent_view_size: Int,
    done_actions: bool,
    confound: Option<Vec<(String, String)>>,
    decorrelate: bool,
    decorrelation: &str,
) -> PyResult<PyGridEnv> {
    let (config, options) = level_setup(
        level_id,
        max_steps,
        agent_view_size,
        done_actions,
        confound,
        decorrelate,
        decorrelation,
    )?;
    let mut level = BabyAiEnv::new(config, options).map_err(env_err)?;
    let words = seed.map(seed_words).transpose()?;
    py.detach(|| level.reset(words.as_deref(), None)).map_err(env_err)?;
    Ok(PyGridEnv::from_level(level))
}

/// `(actions, lengths, success, error_kinds)` returned by `solve_seeds`.
type SolvedSeeds<'py> = (
    Bound<'py, PyArray1<u8>>,
    Bound<'py, PyArray1<u32>>,
    Bound<'py, PyArray1<bool>>,
    Vec<Option<&'static str>>,
);

/// Let the bot play one episode per seed, in parallel across cores (each seed's level as a fresh
/// env's first reset generates it). Returns `(actions, lengths, success, error_kinds)`: every
/// episode's actions concatenated (uint8; split with `np.split(actions, np.cumsum(lengths)[:-1])`),
/// episode lengths (uint32), success flags, and the bot's failure kind per episode (or None).
#[pyfunction]
#[pyo3(signature = (level_id, seeds, bot_mode="faithful", max_steps=None, agent_view_size=Int::of(7), done_actions=false,
                    confound=None, decorrelate=false, decorrelation="recolour"))]
#[allow(clippy::too_many_arguments)]
pub fn solve_seeds<'py>(
    py: Python<'py>,
    level_id: &str,
    seeds: Vec<Bound<'py, PyAny>>,
    bot_mode: &str,
    max_steps: Option<Int>,
    agent_view_size: Int,
    done_actions: bool,
    confound: Option<Vec<(String, String)>>,
    decorrelate: bool,
    decorrelation: &str,
) -> PyResult<SolvedSeeds<'py>> {
    let (config, options) = level_setup(
        level_id,
        max_steps,
        agent_view_size,
        done_actions,
        confound,
        decorrelate,
        decorrelation,
    )?;
    let mode = parse_bot_mode(bot_mode)?;
    let seeds = seeds.iter().map(seed_u128).collect::<PyResult<Vec<_>>>()?;
    let pool = pool(0)?;
    let solved = py
        .detach(|| pool.install(|| gridworld::babyai::vec_env::solve_seeds(&config, &options, mode, &seeds)))
        .map_err(env_err)?;
    let actions: Vec<u8> = solved.iter().flat_map(|s| s.actions.iter().map(|&a| a as u8)).collect();
    let lengths: Vec<u32> = solved.iter().map(|s| s.actions.len() as u32).collect();
    let success: Vec<bool> = solved.iter().map(Solution::success).collect();
    let kinds = solved.iter().map(|s| s.error.as_ref().map(CoreBotError::kind)).collect();
    Ok((actions.into_pyarray(py), lengths.into_pyarray(py), success.into_pyarray(py), kinds))
}

/// Level ids, Minigrid's 96 in registration order, then the extensions. `origin` keeps only
/// `"minigrid"`, `"babyai"` (ICLR-19 levels Minigrid never ported) or `"thesis"` (`Custom-*`).
#[pyfunction]
#[pyo3(signature = (origin=None))]
pub fn level_ids(origin: Option<&str>) -> PyResult<Vec<&'static str>> {
    let want = match origin {
        None => None,
        Some("minigrid") => Some(Origin::Minigrid),
        Some("babyai") => Some(Origin::Babyai),
        Some("thesis") => Some(Origin::Thesis),
        Some(o) => {
            return Err(PyValueError::new_err(format!(
                "origin must be 'minigrid', 'babyai', 'thesis' or None, got {o:?}"
            )))
        }
    };
    Ok(all_levels().into_iter().filter(|c| want.is_none_or(|w| c.origin == w)).map(|c| c.id).collect())
}

/// Parse `confound=[(type, colour), ...]`, `decorrelate` and `decorrelation` into a [`Confound`].
fn parse_confound(
    confound: Option<Vec<(String, String)>>,
    decorrelate: bool,
    decorrelation: &str,
) -> PyResult<Confound> {
    let procedure = Decorrelation::from_name(decorrelation).ok_or_else(|| {
        PyValueError::new_err(format!("decorrelation must be 'recolour' or 'reject', got {decorrelation:?}"))
    })?;
    let pairs = confound.unwrap_or_default();
    if decorrelate && pairs.is_empty() {
        return Err(PyValueError::new_err("decorrelate=True needs confound pairs to break"));
    }
    Ok(confound_from_pairs(&pairs, decorrelate)?.with_decorrelation(procedure))
}

/// The level and its options from the keyword arguments `make` and `VecEnv` share.
pub fn level_setup(
    level_id: &str,
    max_steps: Option<Int>,
    agent_view_size: Int,
    done_actions: bool,
    confound: Option<Vec<(String, String)>>,
    decorrelate: bool,
    decorrelation: &str,
) -> PyResult<(LevelConfig, LevelOptions)> {
    let max_steps = max_steps.map(|m| m.get("max_steps")).transpose()?;
    let agent_view_size = agent_view_size.get("agent_view_size")?;
    let config = level_config_named(level_id)?;
    let confound = parse_confound(confound, decorrelate, decorrelation)?;
    Ok((config, LevelOptions { max_steps, agent_view_size, done_actions, confound }))
}

/// The level `level_id` names, or a ValueError pointing at `level_ids()`.
fn level_config_named(level_id: &str) -> PyResult<LevelConfig> {
    level_config(level_id).ok_or_else(|| {
        PyValueError::new_err(format!("unknown level id {level_id:?}; see nlgoals_rs.level_ids()"))
    })
}

/// A paraphrase of a BabyAI mission by the thesis' synonym substitutions (Table 4.8; what
/// `gen-dataset --paraphrase` stores): verb, colour and object each replaced by a uniform choice
/// among itself and its synonyms, drawn from numpy's generator seeded with `seed` (the same
/// mission and seed, the same paraphrase). Missions of another shape come back unchanged.
#[pyfunction]
pub fn paraphrase_mission(mission: &str, seed: &Bound<'_, PyAny>) -> PyResult<String> {
    let mut rng = nprandom::NpRandom::from_seed_words(&seed_words(seed)?);
    Ok(rollout::babyai::paraphrase::paraphrase(mission, &mut rng))
}
