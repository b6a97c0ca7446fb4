//! `nlgoals_rs.GridEnv` (one Minigrid world, built from an explicit state or a BabyAI level) and
//! `render_tile`: numpy in and out, the GIL released for real work.

use crate::args::{read, write, Int};
use crate::error::{bot_err, describe_array, env_err, value_err};
use crate::levels::parse_bot_mode;
use crate::rng::{rng_from_state, seed_words, RngState, RngStateIn};
use gridworld::babyai::BabyAiEnv;
use gridworld::grid::decode_object;
use gridworld::{Action, EnvConfig, EnvError, GridEnv, ObjId, WorldState};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyArrayDyn, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};

/// A `(type, colour, state)` triple as Python passes it.
type Triple = (u8, u8, u8);

/// A triple as Python passes it in, each entry range-checked by [`triple_in`].
type TripleIn = (Int, Int, Int);

/// The `[type, colour, state]` bytes of an argument triple, or an error naming `what`.
fn triple_in(t: &TripleIn, what: &str) -> PyResult<[u8; 3]> {
    Ok([t.0.get(&format!("{what}[0]"))?, t.1.get(&format!("{what}[1]"))?, t.2.get(&format!("{what}[2]"))?])
}

/// A grid position and the value a dict argument gives it.
type Cell<'py> = ((i64, i64), Bound<'py, PyAny>);

/// A `{(x, y): value}` dict argument as pairs, each coordinate range-checked, naming `what`.
fn cells_in<'py>(dict: Option<&Bound<'py, PyDict>>, what: &str) -> PyResult<Vec<Cell<'py>>> {
    let Some(dict) = dict else { return Ok(Vec::new()) };
    let mut out = Vec::with_capacity(dict.len());
    for (k, v) in dict.iter() {
        let (x, y): (Int, Int) = k.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "{what} keys must be (x, y) int pairs, got {}",
                crate::args::repr(&k)
            ))
        })?;
        let pos = (x.get(&format!("{what} key x"))?, y.get(&format!("{what} key y"))?);
        out.push((pos, v));
    }
    Ok(out)
}

/// `(rewards, terminated, truncated)` returned by `GridEnv.step_many`.
type StepArrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>);

/// The world behind a Python env: built from an explicit state, or a generated BabyAI level.
#[allow(clippy::large_enum_variant)] // one per Python env object; boxing buys nothing
enum World {
    /// Built from an explicit state.
    Plain(GridEnv),
    /// A generated BabyAI level.
    Level(BabyAiEnv),
}

impl World {
    /// One step with the right semantics (a level also runs its verifier).
    fn step(&mut self, a: Action) -> Result<gridworld::StepOutcome, EnvError> {
        match self {
            World::Plain(e) => e.step(a),
            World::Level(l) => l.step(a),
        }
    }
}

impl std::ops::Deref for World {
    type Target = GridEnv;
    fn deref(&self) -> &GridEnv {
        match self {
            World::Plain(e) => e,
            World::Level(l) => &l.env,
        }
    }
}

impl std::ops::DerefMut for World {
    fn deref_mut(&mut self) -> &mut GridEnv {
        match self {
            World::Plain(e) => e,
            World::Level(l) => &mut l.env,
        }
    }
}

/// A Minigrid world with an agent: built from an explicit state (`GridEnv.from_encoding`) or a
/// BabyAI level (`nlgoals_rs.make`).
#[pyclass(module = "nlgoals_rs", name = "GridEnv")]
pub struct PyGridEnv {
    inner: World,
}

impl PyGridEnv {
    /// An env holding a generated level (`nlgoals_rs.make`).
    pub fn from_level(level: BabyAiEnv) -> Self {
        Self { inner: World::Level(level) }
    }

    fn obs<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let v = self.inner.view_size();
        let mut img = Array3::<u8>::zeros((v, v, 3));
        self.inner.observe_into(img.as_slice_mut().expect("fresh array is contiguous"));
        let d = PyDict::new(py);
        d.set_item("image", img.into_pyarray(py))?;
        d.set_item("direction", self.inner.agent_dir())?;
        d.set_item("mission", &self.inner.mission)?;
        Ok(d)
    }

    fn level_mut(&mut self, what: &str) -> PyResult<&mut BabyAiEnv> {
        match &mut self.inner {
            World::Level(l) => Ok(l),
            World::Plain(_) => Err(PyValueError::new_err(format!(
                "{what}: this env was built from an explicit state; the bot needs a BabyAI level (nlgoals_rs.make)"
            ))),
        }
    }

    fn triple_of(&self, id: ObjId) -> Triple {
        let e = self.inner.grid.obj(id).encode();
        (e[0], e[1], e[2])
    }
}

#[pymethods]
impl PyGridEnv {
    /// Build a world from a `(width, height, 3)` uint8 encoding (Minigrid's `grid.encode()` layout),
    /// the agent pose, the carried object as a `(type, colour, state)` triple, and box contents as
    /// `{(x, y): triple}` (plus `carrying_contents` if the carried object is a box). `door_flags`
    /// `{(x, y): (is_open, is_locked)}` sets door flags beyond what an encoding can say (a door can
    /// be open *and* locked after Minigrid's `open_all_doors`).
    #[staticmethod]
    #[pyo3(signature = (encoding, agent_pos, agent_dir, carrying=None, contents=None, carrying_contents=None,
                        door_flags=None, max_steps=Int::of(100), agent_view_size=Int::of(7), see_through_walls=false,
                        mission=String::new()))]
    #[allow(clippy::too_many_arguments)]
    fn from_encoding(
        encoding: &Bound<'_, PyAny>,
        agent_pos: (Int, Int),
        agent_dir: Int,
        carrying: Option<TripleIn>,
        contents: Option<&Bound<'_, PyDict>>,
        carrying_contents: Option<TripleIn>,
        door_flags: Option<&Bound<'_, PyDict>>,
        max_steps: Int,
        agent_view_size: Int,
        see_through_walls: bool,
        mission: String,
    ) -> PyResult<Self> {
        let agent_pos = (agent_pos.0.get("agent_pos[0]")?, agent_pos.1.get("agent_pos[1]")?);
        let agent_dir = agent_dir.get("agent_dir")?;
        let max_steps = max_steps.get("max_steps")?;
        let agent_view_size = agent_view_size.get("agent_view_size")?;
        let encoding = encoding.cast::<PyArrayDyn<u8>>().map_err(|_| {
            let got = describe_array(encoding);
            PyTypeError::new_err(format!(
                "encoding must be a uint8 numpy array of shape (width, height, 3), got {got}"
            ))
        })?;
        let encoding = read(encoding, "encoding")?;
        let shape = encoding.shape();
        if shape.len() != 3 || shape[2] != 3 {
            return Err(PyValueError::new_err(format!(
                "encoding must have shape (width, height, 3), got {shape:?}"
            )));
        }
        let flat: Vec<u8> = encoding.as_array().iter().copied().collect();
        let carrying = carrying.map(|t| triple_in(&t, "carrying")).transpose()?;
        let carrying_contents = carrying_contents.map(|t| triple_in(&t, "carrying_contents")).transpose()?;
        let contents = cells_in(contents, "contents")?
            .into_iter()
            .map(|(p, t)| Ok((p, triple_in(&t.extract()?, "contents value")?)))
            .collect::<PyResult<_>>()?;
        let door_flags = cells_in(door_flags, "door_flags")?
            .into_iter()
            .map(|(p, f)| Ok((p, f.extract::<(bool, bool)>()?)))
            .collect::<PyResult<_>>()?;
        let state = WorldState {
            width: shape[0],
            height: shape[1],
            encoding: &flat,
            agent_pos,
            agent_dir,
            carrying,
            carrying_contents,
            contents,
            door_flags,
            config: EnvConfig { max_steps, agent_view_size, see_through_walls },
            mission,
        };
        Ok(Self { inner: World::Plain(GridEnv::from_state(state).map_err(value_err)?) })
    }

    /// Take one action; returns `(obs, reward, terminated, truncated, info)` like Gymnasium.
    fn step<'py>(&mut self, py: Python<'py>, action: Int) -> PyResult<Bound<'py, PyTuple>> {
        let action = action.get("action")?;
        let a = Action::from_index(action).ok_or_else(|| env_err(EnvError::UnknownAction(action)))?;
        let out = self.inner.step(a).map_err(env_err)?;
        let obs = self.obs(py)?;
        (obs, out.reward, out.terminated, out.truncated, PyDict::new(py)).into_pyobject(py)
    }

    /// Run a whole action sequence in Rust with the GIL released. Writes each step's observation
    /// image into `obs_out` (shape `(n, V, V, 3)`, uint8) when given; returns `(rewards, terminated,
    /// truncated)` arrays. Stops with an error at the first invalid action, naming its index.
    #[pyo3(signature = (actions, obs_out=None))]
    fn step_many<'py>(
        &mut self,
        py: Python<'py>,
        actions: Bound<'py, PyArray1<i64>>,
        obs_out: Option<Bound<'py, PyArray4<u8>>>,
    ) -> PyResult<StepArrays<'py>> {
        let actions = read(&actions, "actions")?;
        let acts = actions.as_slice()?;
        let n = acts.len();
        let v = self.inner.view_size();
        let mut obs_out = obs_out.as_ref().map(|o| write(o, "obs_out")).transpose()?;
        let mut buf = match obs_out.as_mut() {
            Some(o) => {
                if o.shape() != [n, v, v, 3] {
                    return Err(PyValueError::new_err(format!(
                        "obs_out must have shape ({n}, {v}, {v}, 3), got {:?}",
                        o.shape()
                    )));
                }
                Some(o.as_slice_mut().map_err(|_| PyValueError::new_err("obs_out must be C-contiguous"))?)
            }
            None => None,
        };
        let mut rewards = Array1::<f64>::zeros(n);
        let mut terminated = Array1::<bool>::from_elem(n, false);
        let mut truncated = Array1::<bool>::from_elem(n, false);
        let env = &mut self.inner;
        let res: Result<(), (usize, EnvError)> = py.detach(|| {
            let mut scratch = vec![0u8; v * v * 3];
            for (k, &a) in acts.iter().enumerate() {
                let act = Action::from_index(a).ok_or((k, EnvError::UnknownAction(a)))?;
                let o = env.step(act).map_err(|e| (k, e))?;
                rewards[k] = o.reward;
                terminated[k] = o.terminated;
                truncated[k] = o.truncated;
                match buf.as_mut() {
                    Some(b) => env.observe_into(&mut b[k * v * v * 3..(k + 1) * v * v * 3]),
                    None => env.observe_into(&mut scratch),
                }
            }
            Ok(())
        });
        res.map_err(|(k, e)| PyValueError::new_err(format!("actions[{k}]: {e}")))?;
        Ok((rewards.into_pyarray(py), terminated.into_pyarray(py), truncated.into_pyarray(py)))
    }

    /// The current observation dict (`image`, `direction`, `mission`), as Minigrid's `gen_obs`.
    fn observation<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.obs(py)
    }

    /// The visibility mask of the agent's view, `(V, V)` bool indexed `[vx][vy]`.
    fn visibility<'py>(&mut self, py: Python<'py>) -> Bound<'py, PyArray2<bool>> {
        let v = self.inner.view_size();
        let mut m = Array2::<bool>::from_elem((v, v), false);
        self.inner.visibility_into(m.as_slice_mut().expect("contiguous"));
        m.into_pyarray(py)
    }

    /// `grid.encode()`: `(width, height, 3)` uint8, all cells visible.
    fn grid_encoding<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        let g = &self.inner.grid;
        Array3::from_shape_vec((g.width(), g.height(), 3), g.encode()).expect("shape").into_pyarray(py)
    }

    /// `FullyObsWrapper` image: the grid encoding with the agent cell set to `(10, 0, dir)`.
    fn full_encoding<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray3<u8>> {
        let g = &self.inner.grid;
        let mut a = Array3::<u8>::zeros((g.width(), g.height(), 3));
        self.inner.full_encoding_into(a.as_slice_mut().expect("contiguous"));
        a.into_pyarray(py)
    }

    /// Full RGB frame `(height*ts, width*ts, 3)` uint8 (Minigrid's `get_full_render`).
    #[pyo3(signature = (tile_size=Int::of(32), highlight=true))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        tile_size: Int,
        highlight: bool,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let tile_size = tile_size.get("tile_size")?;
        check_tile_size(tile_size)?;
        let (h, w) = self.inner.frame_shape(tile_size);
        check_frame(h, w, tile_size)?;
        let env = &mut self.inner;
        // `to_vec` copies the cached frame without zeroing first; numpy then owns the Vec as is.
        let px = py.detach(|| env.render(tile_size, highlight).to_vec());
        Ok(Array3::from_shape_vec((h, w, 3), px).expect("frame shape").into_pyarray(py))
    }

    /// Agent-view RGB frame `(V*ts, V*ts, 3)` uint8 (Minigrid's `get_pov_render`).
    #[pyo3(signature = (tile_size=Int::of(8)))]
    fn render_agent_view<'py>(
        &mut self,
        py: Python<'py>,
        tile_size: Int,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let tile_size = tile_size.get("tile_size")?;
        check_tile_size(tile_size)?;
        let side = self.inner.view_size() * tile_size;
        check_frame(side, side, tile_size)?;
        let env = &mut self.inner;
        let px = py.detach(|| env.render_agent_view(tile_size).to_vec());
        Ok(Array3::from_shape_vec((side, side, 3), px).expect("frame shape").into_pyarray(py))
    }

    /// Render `n` full frames of the current state into `out` (`(n, H*ts, W*ts, 3)`), for benchmarks
    /// and batch export; the GIL is released for the whole batch.
    #[pyo3(signature = (out, tile_size=Int::of(32), highlight=true))]
    fn render_many(
        &mut self,
        py: Python<'_>,
        out: Bound<'_, PyArray4<u8>>,
        tile_size: Int,
        highlight: bool,
    ) -> PyResult<()> {
        let mut out = write(&out, "out")?;
        let tile_size = tile_size.get("tile_size")?;
        check_tile_size(tile_size)?;
        let (h, w) = self.inner.frame_shape(tile_size);
        let n = out.shape()[0];
        if out.shape()[1..] != [h, w, 3] {
            return Err(PyValueError::new_err(format!(
                "out must have shape (n, {h}, {w}, 3), got {:?}",
                out.shape()
            )));
        }
        let buf = out.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
        let env = &mut self.inner;
        py.detach(|| {
            for frame in buf.chunks_exact_mut(h * w * 3).take(n) {
                env.render_into(tile_size, highlight, frame);
            }
        });
        Ok(())
    }

    /// Generate a new episode (levels only). `seed` restarts the random stream like gymnasium's
    /// `reset(seed=...)`; without it the stream continues. Returns `(obs, info)`.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let words = seed.map(seed_words).transpose()?;
        let World::Level(level) = &mut self.inner else {
            return Err(PyValueError::new_err(
                "reset: this env was built from an explicit state and has no level to generate",
            ));
        };
        let v = level.env.view_size();
        let mut img = Array3::<u8>::zeros((v, v, 3));
        let buf = img.as_slice_mut().expect("fresh array is contiguous");
        py.detach(|| level.reset(words.as_deref(), Some(buf))).map_err(env_err)?;
        let d = PyDict::new(py);
        d.set_item("image", img.into_pyarray(py))?;
        d.set_item("direction", self.inner.agent_dir())?;
        d.set_item("mission", &self.inner.mission)?;
        (d, PyDict::new(py)).into_pyobject(py)
    }

    /// The BabyAI bot's action for the current state (levels only). The first call of an episode
    /// starts a bot, which from then on replans on every step with the action actually taken
    /// (Minigrid's `BabyAIBot.replan(action_taken)`), so this works for DAgger-style relabelling.
    /// Raises `BotError` where Minigrid's bot would crash or hang.
    fn bot_action(&mut self, py: Python<'_>) -> PyResult<u8> {
        let level = self.level_mut("bot_action")?;
        level.bot_action().map(|a| a as u8).map_err(|e| bot_err(py, &e))
    }

    /// Which bot `bot_action` and `solve` use: `"faithful"` (Minigrid's, the default) or `"fixed"`
    /// (succeeds where Minigrid's cannot; see the docs). Setting it drops the bot of this episode.
    #[getter(bot_mode)]
    fn get_bot_mode(&mut self) -> PyResult<&'static str> {
        Ok(self.level_mut("bot_mode")?.bot_mode().name())
    }

    #[setter(bot_mode)]
    fn set_bot_mode(&mut self, mode: &str) -> PyResult<()> {
        let mode = parse_bot_mode(mode)?;
        self.level_mut("bot_mode")?.set_bot_mode(mode);
        Ok(())
    }

    /// The bot's current plan, bottom first (the last subgoal runs next); empty before the first
    /// `bot_action` of an episode.
    fn bot_plan(&mut self) -> PyResult<Vec<String>> {
        let level = self.level_mut("bot_plan")?;
        Ok(level.bot().map(|b| b.stack().iter().map(|s| s.to_string()).collect()).unwrap_or_default())
    }

    /// Play the bot until the episode ends (levels only); the env is left in the final state.
    /// Returns a dict: `actions` (uint8), `rewards` (float64), `terminated`, `truncated`,
    /// `success`, and `error` / `error_kind` (None, or why the bot stopped early).
    fn solve<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let level = self.level_mut("solve")?;
        let s = py.detach(|| level.solve()).map_err(env_err)?;
        let d = PyDict::new(py);
        let actions: Vec<u8> = s.actions.iter().map(|&a| a as u8).collect();
        d.set_item("actions", actions.into_pyarray(py))?;
        d.set_item("success", s.success())?;
        d.set_item("rewards", s.rewards.into_pyarray(py))?;
        d.set_item("terminated", s.terminated)?;
        d.set_item("truncated", s.truncated)?;
        d.set_item("error", s.error.as_ref().map(|e| e.to_string()))?;
        d.set_item("error_kind", s.error.as_ref().map(|e| e.kind()))?;
        Ok(d)
    }

    /// The env's random stream as `(state, inc, buffered 32-bit half or None)` (see `Rng.get_state`).
    #[getter(rng_state)]
    fn get_rng_state(&self) -> RngState {
        self.inner.rng.bitgen().parts()
    }

    /// Restore the random stream from a `rng_state` value.
    #[setter(rng_state)]
    fn set_rng_state(&mut self, state: RngStateIn) -> PyResult<()> {
        self.inner.rng = rng_from_state(state, "rng_state")?;
        Ok(())
    }

    /// What a level remembers across episodes (LevelGen's `locked_room` as `(i, j)` or None).
    #[getter(level_memory)]
    fn get_level_memory(&self) -> Option<(usize, usize)> {
        match &self.inner {
            World::Level(l) => l.memory(),
            World::Plain(_) => None,
        }
    }

    /// Restore `level_memory`.
    #[setter(level_memory)]
    fn set_level_memory(&mut self, memory: Option<(Int, Int)>) -> PyResult<()> {
        let memory = match memory {
            Some((i, j)) => Some((i.get("level_memory[0]")?, j.get("level_memory[1]")?)),
            None => None,
        };
        match &mut self.inner {
            World::Level(l) => l.set_memory(memory).map_err(env_err),
            World::Plain(_) => Err(PyValueError::new_err("level_memory: this env has no level")),
        }
    }

    /// The level id, or None for an env built from an explicit state.
    #[getter]
    fn level_id(&self) -> Option<&'static str> {
        match &self.inner {
            World::Level(l) => Some(l.config.id),
            World::Plain(_) => None,
        }
    }

    /// Generation attempts rejected during the last reset (Minigrid prints one line for each).
    #[getter]
    fn rejections(&self) -> u32 {
        match &self.inner {
            World::Level(l) => l.rejections,
            World::Plain(_) => 0,
        }
    }

    /// Agent position `(x, y)`.
    #[getter]
    fn agent_pos(&self) -> (i64, i64) {
        self.inner.agent_pos()
    }

    /// Agent direction (0 = east, 1 = south, 2 = west, 3 = north).
    #[getter]
    fn agent_dir(&self) -> u8 {
        self.inner.agent_dir()
    }

    /// The carried object's `(type, colour, state)`, or None.
    #[getter]
    fn carrying(&self) -> Option<Triple> {
        self.inner.carrying().map(|id| self.triple_of(id))
    }

    /// Steps taken so far.
    #[getter]
    fn step_count(&self) -> u32 {
        self.inner.step_count
    }

    /// Episode step limit.
    #[getter]
    fn max_steps(&self) -> u32 {
        self.inner.config().max_steps
    }

    /// Side of the egocentric view.
    #[getter]
    fn agent_view_size(&self) -> usize {
        self.inner.view_size()
    }

    /// Grid width in cells.
    #[getter]
    fn width(&self) -> usize {
        self.inner.grid.width()
    }

    /// Grid height in cells.
    #[getter]
    fn height(&self) -> usize {
        self.inner.grid.height()
    }

    /// The mission string.
    #[getter]
    fn mission(&self) -> String {
        self.inner.mission.clone()
    }

    /// The `(type, colour, state)` inside the box at `(x, y)`, or None if it is empty.
    fn box_contents(&self, x: Int, y: Int) -> PyResult<Option<Triple>> {
        let (x, y): (i64, i64) = (x.get("x")?, y.get("y")?);
        let g = &self.inner.grid;
        if !g.in_bounds(x, y) {
            return Err(PyIndexError::new_err(format!("({x}, {y}) is outside the grid")));
        }
        match g.get_obj(x as usize, y as usize) {
            Some(o) if o.kind == gridworld::ObjectType::Box => Ok(o.contains.map(|c| self.triple_of(c))),
            _ => Err(PyValueError::new_err(format!("there is no box at ({x}, {y})"))),
        }
    }

    fn __repr__(&self) -> String {
        let (x, y) = self.inner.agent_pos();
        format!(
            "GridEnv({}x{}, agent=({x}, {y}) dir {}, step {}/{})",
            self.inner.grid.width(),
            self.inner.grid.height(),
            self.inner.agent_dir(),
            self.inner.step_count,
            self.inner.config().max_steps
        )
    }
}

/// Largest frame `render` will allocate; beyond it an allocation failure would abort the process.
const MAX_FRAME_BYTES: usize = 1 << 31;

/// `tile_size` in 1..=1024, or a ValueError naming it.
pub fn check_tile_size(tile_size: usize) -> PyResult<()> {
    if tile_size == 0 || tile_size > 1024 {
        return Err(PyValueError::new_err(format!("tile_size must be in 1..=1024, got {tile_size}")));
    }
    Ok(())
}

/// A frame of `h x w` pixels under [`MAX_FRAME_BYTES`], or a ValueError naming `tile_size`.
fn check_frame(h: usize, w: usize, tile_size: usize) -> PyResult<()> {
    if h * w * 3 > MAX_FRAME_BYTES {
        return Err(PyValueError::new_err(format!(
            "tile_size {tile_size} gives a {h}x{w} frame, over the {MAX_FRAME_BYTES}-byte limit"
        )));
    }
    Ok(())
}

/// Render one tile like Minigrid's `Grid.render_tile`: `obj` is a `(type, colour, state)` triple or
/// None for an empty cell. Returns `(tile_size, tile_size, 3)` uint8.
#[pyfunction]
#[pyo3(signature = (obj, agent_dir=None, highlight=false, tile_size=Int::of(32)))]
pub fn render_tile<'py>(
    py: Python<'py>,
    obj: Option<TripleIn>,
    agent_dir: Option<Int>,
    highlight: bool,
    tile_size: Int,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let tile_size = tile_size.get("tile_size")?;
    let agent_dir = agent_dir.map(|d| d.get::<u8>("agent_dir")).transpose()?;
    check_tile_size(tile_size)?;
    if let Some(d) = agent_dir.filter(|&d| d > 3) {
        return Err(PyValueError::new_err(format!("agent_dir must be 0..=3 or None, got {d}")));
    }
    let enc = match obj {
        Some(t) => decode_object(triple_in(&t, "obj")?, "obj").map_err(value_err)?.map(|o| o.encode()),
        None => None,
    };
    let px = py.detach(|| gridworld::render_tile(enc, agent_dir, highlight, tile_size));
    Ok(Array3::from_shape_vec((tile_size, tile_size, 3), px).expect("shape").into_pyarray(py))
}
