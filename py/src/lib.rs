//! PyO3 bindings: the native module behind `nlgoals_rs`. The only crate that knows about Python.
//!
//! Conventions: every error names the argument or value at fault and becomes a Python exception;
//! calls that do real work release the GIL; arrays go out as numpy arrays of the documented shape.

mod dataset;
mod tabletop;
mod tabletop_dataset;

use gridworld::babyai::bot::{BotError as CoreBotError, BotMode};
use gridworld::babyai::confound::{Confound, Decorrelation};
use gridworld::babyai::levels::level_config;
use gridworld::babyai::vec_env::{StepBuffers, VecEnv};
use gridworld::babyai::{BabyAiEnv, LevelOptions, Solution};
use gridworld::grid::decode_object;
use gridworld::{Action, Color, EnvConfig, EnvError, Grid, GridEnv, ObjId};
use nprandom::{NpRandom, Pcg64};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyArrayMethods, PyReadonlyArray1,
    PyReadonlyArrayDyn, PyReadwriteArray4, PyUntypedArrayMethods,
};
use pyo3::exceptions::{PyIndexError, PyRuntimeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

fn env_err(e: EnvError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// Little-endian 32-bit words of a non-negative Python int of any size (numpy's seed entropy).
fn seed_words(seed: &Bound<'_, PyAny>) -> PyResult<Vec<u32>> {
    if seed.is_instance_of::<pyo3::types::PyBool>() || !seed.is_instance_of::<pyo3::types::PyInt>() {
        return Err(PyTypeError::new_err(format!("seed must be a non-negative int, got {}", seed.repr()?)));
    }
    if seed.lt(0)? {
        return Err(PyValueError::new_err(format!("seed must be non-negative, got {seed}")));
    }
    let bits: usize = seed.call_method0("bit_length")?.extract()?;
    let n_words = bits.div_ceil(32).max(1);
    let bytes: Vec<u8> = seed.call_method1("to_bytes", (n_words * 4, "little"))?.extract()?;
    Ok(bytes.chunks(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
}

/// numpy's `Generator(PCG64(SeedSequence(seed)))`, bit for bit, with Minigrid's helpers.
#[pyclass(module = "nlgoals_rs", name = "Rng")]
#[derive(Clone)]
struct PyRng {
    inner: NpRandom,
}

#[pymethods]
impl PyRng {
    #[new]
    fn new(seed: &Bound<'_, PyAny>) -> PyResult<Self> {
        Ok(Self { inner: NpRandom::from_seed_words(&seed_words(seed)?) })
    }

    /// `integers(low, high)`, high exclusive.
    fn integers(&mut self, low: i64, high: i64) -> PyResult<i64> {
        if high <= low {
            return Err(PyValueError::new_err(format!("high must be > low, got low={low} high={high}")));
        }
        Ok(self.inner.integers(low, high))
    }

    /// `uniform(low, high)`; like numpy, `high - low` must be finite and non-negative.
    #[pyo3(signature = (low=0.0, high=1.0))]
    fn uniform(&mut self, low: f64, high: f64) -> PyResult<f64> {
        check_uniform_range(low, high)?;
        Ok(self.inner.uniform(low, high))
    }

    /// A mixed stream of draws in one call: where `ops[k] == 0` draw `integers(int_low[k],
    /// int_high[k])` into `ints[k]`, where `ops[k] == 1` draw `uniform(float_low[k], float_high[k])`
    /// into `floats[k]`. Returns `(ints, floats)`; unused slots hold 0.
    fn mixed<'py>(
        &mut self,
        py: Python<'py>,
        ops: PyReadonlyArray1<'py, u8>,
        int_low: PyReadonlyArray1<'py, i64>,
        int_high: PyReadonlyArray1<'py, i64>,
        float_low: PyReadonlyArray1<'py, f64>,
        float_high: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<MixedDraws<'py>> {
        let (ops, il, ih, fl, fh) = (
            ops.as_slice()?,
            int_low.as_slice()?,
            int_high.as_slice()?,
            float_low.as_slice()?,
            float_high.as_slice()?,
        );
        let n = ops.len();
        for (name, len) in
            [("int_low", il.len()), ("int_high", ih.len()), ("float_low", fl.len()), ("float_high", fh.len())]
        {
            if len != n {
                return Err(PyValueError::new_err(format!("{name} has length {len}, ops has {n}")));
            }
        }
        if let Some(k) = (0..n).find(|&k| ops[k] > 1 || (ops[k] == 0 && ih[k] <= il[k])) {
            return Err(PyValueError::new_err(format!(
                "draw {k}: op {} with int_low={} int_high={} is invalid (op must be 0 or 1, and high > low)",
                ops[k], il[k], ih[k]
            )));
        }
        for k in (0..n).filter(|&k| ops[k] == 1) {
            check_uniform_range(fl[k], fh[k]).map_err(|e| PyValueError::new_err(format!("draw {k}: {e}")))?;
        }
        let mut ints = Array1::<i64>::zeros(n);
        let mut floats = Array1::<f64>::zeros(n);
        let rng = &mut self.inner;
        py.detach(|| {
            for k in 0..n {
                if ops[k] == 0 {
                    ints[k] = rng.integers(il[k], ih[k]);
                } else {
                    floats[k] = rng.uniform(fl[k], fh[k]);
                }
            }
        });
        Ok((ints.into_pyarray(py), floats.into_pyarray(py)))
    }

    /// Minigrid `_rand_bool()`.
    fn rand_bool(&mut self) -> bool {
        self.inner.rand_bool()
    }

    /// Minigrid `_rand_elem(seq)`.
    fn rand_elem<'py>(&mut self, seq: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        let items: Vec<Bound<'py, PyAny>> = seq.try_iter()?.collect::<PyResult<_>>()?;
        if items.is_empty() {
            return Err(PyValueError::new_err("rand_elem: seq is empty"));
        }
        Ok(items[self.inner.rand_index(items.len())].clone())
    }

    /// Minigrid `_rand_subset(seq, n)` (removal by first equal element, like `list.remove`).
    fn rand_subset<'py>(&mut self, seq: &Bound<'py, PyAny>, n: usize) -> PyResult<Vec<Bound<'py, PyAny>>> {
        let mut pool: Vec<Bound<'py, PyAny>> = seq.try_iter()?.collect::<PyResult<_>>()?;
        if n > pool.len() {
            return Err(PyValueError::new_err(format!(
                "rand_subset: n = {n} exceeds len(seq) = {}",
                pool.len()
            )));
        }
        let mut out = Vec::with_capacity(n);
        while out.len() < n {
            let e = pool[self.inner.rand_index(pool.len())].clone();
            let mut first = None;
            for (i, x) in pool.iter().enumerate() {
                if x.eq(&e)? {
                    first = Some(i);
                    break;
                }
            }
            pool.remove(first.expect("drawn element is in the pool"));
            out.push(e);
        }
        Ok(out)
    }

    /// Minigrid `_rand_color()`: a name from the sorted `COLOR_NAMES`.
    fn rand_color(&mut self) -> &'static str {
        Color::random(&mut self.inner).name()
    }

    /// Minigrid `_rand_pos(x_low, x_high, y_low, y_high)`.
    fn rand_pos(&mut self, x_low: i64, x_high: i64, y_low: i64, y_high: i64) -> PyResult<(i64, i64)> {
        if x_high <= x_low || y_high <= y_low {
            return Err(PyValueError::new_err("rand_pos: each high must exceed its low"));
        }
        Ok(self.inner.rand_pos(x_low, x_high, y_low, y_high))
    }

    /// The bit generator state `(state, inc, buffered 32-bit half or None)`.
    fn get_state(&self) -> (u128, u128, Option<u32>) {
        self.inner.bitgen().parts()
    }

    /// Restore a state returned by `get_state`.
    fn set_state(&mut self, state: (u128, u128, Option<u32>)) {
        self.inner = NpRandom::from_bitgen(Pcg64::from_parts(state.0, state.1, state.2));
    }

    fn __getstate__(&self) -> (u128, u128, Option<u32>) {
        self.get_state()
    }

    fn __setstate__(&mut self, state: (u128, u128, Option<u32>)) {
        self.set_state(state)
    }

    fn __getnewargs__(&self) -> (u32,) {
        (0,)
    }
}

fn check_uniform_range(low: f64, high: f64) -> PyResult<()> {
    let range = high - low;
    if range.is_nan() || range < 0.0 || range.is_infinite() {
        return Err(PyValueError::new_err(format!(
            "uniform: high - low must be finite and >= 0, got low={low} high={high}"
        )));
    }
    Ok(())
}

type Triple = (u8, u8, u8);
/// `(ints, floats)` returned by `Rng.mixed`.
type MixedDraws<'py> = (Bound<'py, PyArray1<i64>>, Bound<'py, PyArray1<f64>>);
/// `(rewards, terminated, truncated)` returned by `GridEnv.step_many`.
type StepArrays<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>, Bound<'py, PyArray1<bool>>);

pyo3::create_exception!(
    nlgoals_rs,
    BotError,
    PyRuntimeError,
    "The BabyAI bot cannot go on: `kind` names the failure (Minigrid's bot crashes or hangs there)."
);

/// A bot mode from its name.
fn parse_bot_mode(mode: &str) -> PyResult<BotMode> {
    BotMode::from_name(mode)
        .ok_or_else(|| PyValueError::new_err(format!("bot_mode must be 'faithful' or 'fixed', got {mode:?}")))
}

/// A `BotError` exception carrying `kind`.
fn bot_err(py: Python<'_>, e: &CoreBotError) -> PyErr {
    let err = BotError::new_err(e.to_string());
    if let Err(set) = err.value(py).setattr("kind", e.kind()) {
        return set;
    }
    err
}

/// The world behind a Python env: built from an explicit state, or a generated BabyAI level.
#[allow(clippy::large_enum_variant)] // one per Python env object; boxing buys nothing
enum World {
    Plain(GridEnv),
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
struct PyGridEnv {
    inner: World,
}

/// Decode a triple into an arena object, with its optional box contents.
fn add_decoded(grid: &mut Grid, t: Triple, contents: Option<Triple>, what: &str) -> PyResult<Option<ObjId>> {
    let obj = decode_object([t.0, t.1, t.2], what).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let Some(mut obj) = obj else { return Ok(None) };
    if let Some(c) = contents {
        if obj.kind != gridworld::ObjectType::Box {
            return Err(PyValueError::new_err(format!(
                "{what}: contents given for a {}, not a box",
                obj.kind
            )));
        }
        obj.contains = add_decoded(grid, c, None, &format!("contents of {what}"))?;
    }
    Ok(Some(grid.add_object(obj)))
}

impl PyGridEnv {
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
                        door_flags=None, max_steps=100, agent_view_size=7, see_through_walls=false,
                        mission=String::new()))]
    #[allow(clippy::too_many_arguments)]
    fn from_encoding(
        encoding: &Bound<'_, PyAny>,
        agent_pos: (i64, i64),
        agent_dir: u8,
        carrying: Option<Triple>,
        contents: Option<std::collections::HashMap<(i64, i64), Triple>>,
        carrying_contents: Option<Triple>,
        door_flags: Option<std::collections::HashMap<(i64, i64), (bool, bool)>>,
        max_steps: u32,
        agent_view_size: usize,
        see_through_walls: bool,
        mission: String,
    ) -> PyResult<Self> {
        let encoding: PyReadonlyArrayDyn<'_, u8> = encoding.extract().map_err(|_| {
            let got = describe_array(encoding);
            PyTypeError::new_err(format!(
                "encoding must be a uint8 numpy array of shape (width, height, 3), got {got}"
            ))
        })?;
        let shape = encoding.shape();
        if shape.len() != 3 || shape[2] != 3 {
            return Err(PyValueError::new_err(format!(
                "encoding must have shape (width, height, 3), got {shape:?}"
            )));
        }
        let (w, h) = (shape[0], shape[1]);
        let flat: Vec<u8> = encoding.as_array().iter().copied().collect();
        let mut grid =
            Grid::decode(w, h, &flat).map_err(|e| PyValueError::new_err(format!("encoding: {e}")))?;
        for ((x, y), c) in contents.unwrap_or_default() {
            if !grid.in_bounds(x, y) {
                return Err(PyValueError::new_err(format!(
                    "contents: position ({x}, {y}) is outside the grid"
                )));
            }
            let what = format!("contents at ({x}, {y})");
            let Some(id) = grid.get(x as usize, y as usize) else {
                return Err(PyValueError::new_err(format!("{what}: there is no box at ({x}, {y})")));
            };
            if grid.obj(id).kind != gridworld::ObjectType::Box {
                return Err(PyValueError::new_err(format!(
                    "{what}: the object there is a {}, not a box",
                    grid.obj(id).kind
                )));
            }
            grid.obj_mut(id).contains = add_decoded(&mut grid, c, None, &what)?;
        }
        for ((x, y), (is_open, is_locked)) in door_flags.unwrap_or_default() {
            let door = grid
                .in_bounds(x, y)
                .then(|| grid.get(x as usize, y as usize))
                .flatten()
                .filter(|&id| grid.obj(id).kind == gridworld::ObjectType::Door);
            let Some(id) = door else {
                return Err(PyValueError::new_err(format!("door_flags: there is no door at ({x}, {y})")));
            };
            let d = grid.obj_mut(id);
            d.is_open = is_open;
            d.is_locked = is_locked;
        }
        let carried = match carrying {
            Some(t) => add_decoded(&mut grid, t, carrying_contents, "carrying")?,
            None if carrying_contents.is_some() => {
                return Err(PyValueError::new_err("carrying_contents given without carrying"));
            }
            None => None,
        };
        if let Some(id) = carried {
            if !grid.obj(id).can_pickup() {
                return Err(PyValueError::new_err(format!(
                    "carrying: a {} cannot be carried",
                    grid.obj(id).kind
                )));
            }
        }
        let config = EnvConfig { max_steps, agent_view_size, see_through_walls };
        let env = GridEnv::new(grid, agent_pos, agent_dir, carried, config, mission).map_err(env_err)?;
        Ok(Self { inner: World::Plain(env) })
    }

    /// Take one action; returns `(obs, reward, terminated, truncated, info)` like Gymnasium.
    fn step<'py>(&mut self, py: Python<'py>, action: i64) -> PyResult<Bound<'py, PyTuple>> {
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
        actions: PyReadonlyArray1<'py, i64>,
        obs_out: Option<PyReadwriteArray4<'py, u8>>,
    ) -> PyResult<StepArrays<'py>> {
        let acts = actions.as_slice()?;
        let n = acts.len();
        let v = self.inner.view_size();
        let mut obs_out = obs_out;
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
    #[pyo3(signature = (tile_size=32, highlight=true))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        tile_size: usize,
        highlight: bool,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        check_tile_size(tile_size)?;
        let (h, w) = self.inner.frame_shape(tile_size);
        check_frame(h, w, tile_size)?;
        let env = &mut self.inner;
        // `to_vec` copies the cached frame without zeroing first; numpy then owns the Vec as is.
        let px = py.detach(|| env.render(tile_size, highlight).to_vec());
        Ok(Array3::from_shape_vec((h, w, 3), px).expect("frame shape").into_pyarray(py))
    }

    /// Agent-view RGB frame `(V*ts, V*ts, 3)` uint8 (Minigrid's `get_pov_render`).
    #[pyo3(signature = (tile_size=8))]
    fn render_agent_view<'py>(
        &mut self,
        py: Python<'py>,
        tile_size: usize,
    ) -> PyResult<Bound<'py, PyArray3<u8>>> {
        check_tile_size(tile_size)?;
        let side = self.inner.view_size() * tile_size;
        check_frame(side, side, tile_size)?;
        let env = &mut self.inner;
        let px = py.detach(|| env.render_agent_view(tile_size).to_vec());
        Ok(Array3::from_shape_vec((side, side, 3), px).expect("frame shape").into_pyarray(py))
    }

    /// Render `n` full frames of the current state into `out` (`(n, H*ts, W*ts, 3)`), for benchmarks
    /// and batch export; the GIL is released for the whole batch.
    #[pyo3(signature = (out, tile_size=32, highlight=true))]
    fn render_many(
        &mut self,
        py: Python<'_>,
        mut out: PyReadwriteArray4<'_, u8>,
        tile_size: usize,
        highlight: bool,
    ) -> PyResult<()> {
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
    fn get_rng_state(&self) -> (u128, u128, Option<u32>) {
        self.inner.rng.bitgen().parts()
    }

    /// Restore the random stream from a `rng_state` value.
    #[setter(rng_state)]
    fn set_rng_state(&mut self, state: (u128, u128, Option<u32>)) {
        self.inner.rng = NpRandom::from_bitgen(Pcg64::from_parts(state.0, state.1, state.2));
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
    fn set_level_memory(&mut self, memory: Option<(usize, usize)>) -> PyResult<()> {
        match &mut self.inner {
            World::Level(l) => {
                l.set_memory(memory);
                Ok(())
            }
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
    fn box_contents(&self, x: i64, y: i64) -> PyResult<Option<Triple>> {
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

/// `dtype` and `shape` of an array-like, or its type name, for error messages.
fn describe_array(obj: &Bound<'_, PyAny>) -> String {
    match (obj.getattr("dtype"), obj.getattr("shape")) {
        (Ok(d), Ok(s)) => format!("dtype {d} shape {s}"),
        _ => obj.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an unknown object".into()),
    }
}

/// Largest frame `render` will allocate; beyond it an allocation failure would abort the process.
const MAX_FRAME_BYTES: usize = 1 << 31;

/// `tile_size` in 1..=1024, or a ValueError naming it.
pub(crate) fn check_tile_size(tile_size: usize) -> PyResult<()> {
    if tile_size == 0 || tile_size > 1024 {
        return Err(PyValueError::new_err(format!("tile_size must be in 1..=1024, got {tile_size}")));
    }
    Ok(())
}

fn check_frame(h: usize, w: usize, tile_size: usize) -> PyResult<()> {
    if h * w * 3 > MAX_FRAME_BYTES {
        return Err(PyValueError::new_err(format!(
            "tile_size {tile_size} gives a {h}x{w} frame, over the {MAX_FRAME_BYTES}-byte limit"
        )));
    }
    Ok(())
}

/// Panics inside Rust; exists so the tests can check that a panic becomes a Python exception.
#[pyfunction]
fn _panic_for_tests() {
    panic!("deliberate panic from nlgoals_rs._native._panic_for_tests");
}

/// Render one tile like Minigrid's `Grid.render_tile`: `obj` is a `(type, colour, state)` triple or
/// None for an empty cell. Returns `(tile_size, tile_size, 3)` uint8.
#[pyfunction]
#[pyo3(signature = (obj, agent_dir=None, highlight=false, tile_size=32))]
fn render_tile<'py>(
    py: Python<'py>,
    obj: Option<Triple>,
    agent_dir: Option<u8>,
    highlight: bool,
    tile_size: usize,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    check_tile_size(tile_size)?;
    if let Some(d) = agent_dir.filter(|&d| d > 3) {
        return Err(PyValueError::new_err(format!("agent_dir must be 0..=3 or None, got {d}")));
    }
    let enc = match obj {
        Some(t) => decode_object([t.0, t.1, t.2], "obj")
            .map_err(|e| PyValueError::new_err(e.to_string()))?
            .map(|o| o.encode()),
        None => None,
    };
    let px = py.detach(|| gridworld::render_tile(enc, agent_dir, highlight, tile_size));
    Ok(Array3::from_shape_vec((tile_size, tile_size, 3), px).expect("shape").into_pyarray(py))
}

/// Create a BabyAI level by its Minigrid id (e.g. `"BabyAI-GoToLocal-v0"`), reset with `seed`.
#[pyfunction]
#[pyo3(signature = (level_id, seed=None, max_steps=None, agent_view_size=7, done_actions=false,
                    confound=None, decorrelate=false, decorrelation="recolour"))]
#[allow(clippy::too_many_arguments)]
fn make(
    py: Python<'_>,
    level_id: &str,
    seed: Option<&Bound<'_, PyAny>>,
    max_steps: Option<u32>,
    agent_view_size: usize,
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
    Ok(PyGridEnv { inner: World::Level(level) })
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
#[pyo3(signature = (level_id, seeds, bot_mode="faithful", max_steps=None, agent_view_size=7, done_actions=false,
                    confound=None, decorrelate=false, decorrelation="recolour"))]
#[allow(clippy::too_many_arguments)]
fn solve_seeds<'py>(
    py: Python<'py>,
    level_id: &str,
    seeds: Vec<Bound<'py, PyAny>>,
    bot_mode: &str,
    max_steps: Option<u32>,
    agent_view_size: usize,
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
    let solved = py
        .detach(|| gridworld::babyai::vec_env::solve_seeds(&config, &options, mode, &seeds))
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
fn level_ids(origin: Option<&str>) -> PyResult<Vec<&'static str>> {
    use gridworld::babyai::levels::{all_levels, Origin};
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
    let mut pairs = Vec::new();
    for (k, (t, c)) in confound.unwrap_or_default().iter().enumerate() {
        let kind = gridworld::ObjectType::from_name(t)
            .ok_or_else(|| PyValueError::new_err(format!("confound[{k}]: unknown object type {t:?}")))?;
        let color = gridworld::Color::from_name(c)
            .ok_or_else(|| PyValueError::new_err(format!("confound[{k}]: unknown colour {c:?}")))?;
        pairs.push((kind, color));
    }
    if decorrelate && pairs.is_empty() {
        return Err(PyValueError::new_err("decorrelate=True needs confound pairs to break"));
    }
    Ok(Confound::new(pairs, decorrelate).map_err(PyValueError::new_err)?.with_decorrelation(procedure))
}

/// The level and its options from the keyword arguments `make` and `VecEnv` share.
fn level_setup(
    level_id: &str,
    max_steps: Option<u32>,
    agent_view_size: usize,
    done_actions: bool,
    confound: Option<Vec<(String, String)>>,
    decorrelate: bool,
    decorrelation: &str,
) -> PyResult<(gridworld::babyai::levels::LevelConfig, LevelOptions)> {
    let config = level_config_named(level_id)?;
    let confound = parse_confound(confound, decorrelate, decorrelation)?;
    Ok((config, LevelOptions { max_steps, agent_view_size, done_actions, confound }))
}

fn level_config_named(level_id: &str) -> PyResult<gridworld::babyai::levels::LevelConfig> {
    level_config(level_id).ok_or_else(|| {
        PyValueError::new_err(format!("unknown level id {level_id:?}; see nlgoals_rs.level_ids()"))
    })
}

/// A non-negative int seed below 2**128.
fn seed_u128(seed: &Bound<'_, PyAny>) -> PyResult<u128> {
    let words = seed_words(seed)?;
    if words.len() > 4 {
        return Err(PyValueError::new_err(format!("VecEnv seeds must be below 2**128, got {seed}")));
    }
    Ok(words.iter().rev().fold(0u128, |acc, &w| (acc << 32) | w as u128))
}

/// `num_envs` copies of a BabyAI level stepped together in Rust across cores.
///
/// Auto-reset is gymnasium's *same-step* mode: when an episode ends, the env resets within the
/// same `step`; the returned observation is the new episode's first and the final one is in
/// `info["final_obs"]` (rows flagged by `info["_final_obs"]`). Env `i` is seeded `seed + i`.
/// The returned arrays are owned by the VecEnv and overwritten by the next call: copy to keep.
#[pyclass(module = "nlgoals_rs", name = "VecEnv")]
struct PyVecEnv {
    inner: VecEnv,
    obs: Py<PyArray4<u8>>,
    final_obs: Py<PyArray4<u8>>,
    directions: Py<PyArray1<i64>>,
    rewards: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    /// Current missions as a Python list, updated only where an episode restarted.
    missions: Py<PyList>,
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (level_id, num_envs, seed=None, max_steps=None, agent_view_size=7, done_actions=false,
                        confound=None, decorrelate=false, decorrelation="recolour", bot_mode="faithful",
                        autoreset=true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        level_id: &str,
        num_envs: usize,
        seed: Option<&Bound<'_, PyAny>>,
        max_steps: Option<u32>,
        agent_view_size: usize,
        done_actions: bool,
        confound: Option<Vec<(String, String)>>,
        decorrelate: bool,
        decorrelation: &str,
        bot_mode: &str,
        autoreset: bool,
    ) -> PyResult<Self> {
        let (config, options) = level_setup(
            level_id,
            max_steps,
            agent_view_size,
            done_actions,
            confound,
            decorrelate,
            decorrelation,
        )?;
        let seed = seed.map(seed_u128).transpose()?;
        let bot_mode = parse_bot_mode(bot_mode)?;
        let mut inner = py.detach(|| VecEnv::new(config, options, num_envs, seed)).map_err(env_err)?;
        inner.set_bot_mode(bot_mode);
        inner.set_autoreset(autoreset);
        let v = agent_view_size;
        Self {
            inner,
            obs: PyArray4::zeros(py, [num_envs, v, v, 3], false).unbind(),
            final_obs: PyArray4::zeros(py, [num_envs, v, v, 3], false).unbind(),
            directions: PyArray1::zeros(py, [num_envs], false).unbind(),
            rewards: PyArray1::zeros(py, [num_envs], false).unbind(),
            terminated: PyArray1::zeros(py, [num_envs], false).unbind(),
            truncated: PyArray1::zeros(py, [num_envs], false).unbind(),
            missions: PyList::empty(py).unbind(),
        }
        .with_missions(py)
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Current missions, one per env (a fresh list).
    fn missions(&self) -> Vec<String> {
        self.inner.envs().iter().map(|e| e.env.mission.clone()).collect()
    }

    /// Reset every env (env `i` with `seed + i`, or with `seeds[i]`); returns `(obs, info)`.
    #[pyo3(signature = (seed=None, seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
        seeds: Option<Vec<Bound<'py, PyAny>>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let seed = seed.map(seed_u128).transpose()?;
        let seeds = seeds.map(|s| s.iter().map(seed_u128).collect::<PyResult<Vec<_>>>()).transpose()?;
        {
            let mut obs = self.obs.bind(py).readwrite();
            let buf = obs.as_slice_mut().map_err(|_| PyValueError::new_err("obs buffer not contiguous"))?;
            let inner = &mut self.inner;
            match (seed, seeds) {
                (Some(_), Some(_)) => return Err(PyValueError::new_err("give seed or seeds, not both")),
                (_, Some(seeds)) => py.detach(|| inner.reset_seeds(&seeds, Some(buf))).map_err(env_err)?,
                (seed, None) => py.detach(|| inner.reset(seed, Some(buf))).map_err(env_err)?,
            }
        }
        self.missions = PyList::new(py, self.missions())?.unbind();
        {
            let mut d = self.directions.bind(py).readwrite();
            for (slot, e) in d.as_slice_mut().expect("contiguous").iter_mut().zip(self.inner.envs()) {
                *slot = e.env.agent_dir() as i64;
            }
        }
        let obs = self.obs_dict(py)?;
        (obs, PyDict::new(py)).into_pyobject(py)
    }

    /// Step env `i` with `actions[i]`; returns `(obs, rewards, terminated, truncated, info)`.
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray1<'py, i64>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        let acts = actions.as_slice()?;
        if acts.len() != self.inner.len() {
            return Err(PyValueError::new_err(format!(
                "actions has length {}, expected num_envs = {}",
                acts.len(),
                self.inner.len()
            )));
        }
        {
            let mut obs = self.obs.bind(py).readwrite();
            let mut fin = self.final_obs.bind(py).readwrite();
            let mut d = self.directions.bind(py).readwrite();
            let mut r = self.rewards.bind(py).readwrite();
            let mut te = self.terminated.bind(py).readwrite();
            let mut tr = self.truncated.bind(py).readwrite();
            let bufs = StepBuffers {
                obs: obs.as_slice_mut().expect("contiguous"),
                directions: d.as_slice_mut().expect("contiguous"),
                rewards: r.as_slice_mut().expect("contiguous"),
                terminated: te.as_slice_mut().expect("contiguous"),
                truncated: tr.as_slice_mut().expect("contiguous"),
                final_obs: fin.as_slice_mut().expect("contiguous"),
            };
            let inner = &mut self.inner;
            py.detach(|| inner.step(acts, bufs))
                .map_err(|(i, e)| PyValueError::new_err(format!("env {i} (actions[{i}]): {e}")))?;
        }
        let obs = self.obs_dict(py)?;
        let info = PyDict::new(py);
        let ended: Vec<bool> = {
            let te = self.terminated.bind(py).readonly();
            let tr = self.truncated.bind(py).readonly();
            te.as_slice()?.iter().zip(tr.as_slice()?).map(|(a, b)| *a || *b).collect()
        };
        let missions = self.missions.bind(py);
        for (i, _) in ended.iter().enumerate().filter(|(_, e)| **e) {
            missions.set_item(i, &self.inner.envs()[i].env.mission)?;
        }
        info.set_item("final_obs", self.final_obs.bind(py))?;
        info.set_item("_final_obs", ended.into_pyarray(py))?;
        (obs, self.rewards.bind(py), self.terminated.bind(py), self.truncated.bind(py), info)
            .into_pyobject(py)
    }

    /// The bot's action for every env (see `GridEnv.bot_action`), computed in parallel; `-1`
    /// where the bot failed this episode (`bot_error(i)` says why). Fills `out` if given.
    #[pyo3(signature = (out=None))]
    fn bot_actions<'py>(
        &mut self,
        py: Python<'py>,
        out: Option<Bound<'py, PyArray1<i64>>>,
    ) -> PyResult<Bound<'py, PyArray1<i64>>> {
        let n = self.inner.len();
        let out = match out {
            Some(o) if o.len() == n => o,
            Some(o) => {
                return Err(PyValueError::new_err(format!(
                    "out has length {}, expected num_envs = {n}",
                    o.len()
                )))
            }
            None => PyArray1::zeros(py, [n], false),
        };
        {
            let mut w = out.readwrite();
            let buf = w.as_slice_mut().map_err(|_| PyValueError::new_err("out must be contiguous"))?;
            let inner = &mut self.inner;
            py.detach(|| inner.bot_actions(buf));
        }
        Ok(out)
    }

    /// Every env's full top-down frame, (num_envs, H, W, 3) uint8, rendered in parallel with the
    /// GIL released (Minigrid's `get_frame(highlight, tile_size)` per env). Fills `out` if given.
    #[pyo3(signature = (tile_size=28, highlight=false, out=None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        tile_size: usize,
        highlight: bool,
        out: Option<Bound<'py, PyArray4<u8>>>,
    ) -> PyResult<Bound<'py, PyArray4<u8>>> {
        check_tile_size(tile_size)?;
        let n = self.inner.len();
        let (h, w) = self
            .inner
            .frame_shape(tile_size)
            .ok_or_else(|| PyValueError::new_err("envs differ in grid size"))?;
        let out = match out {
            Some(o) if o.shape() == [n, h, w, 3] => o,
            Some(o) => {
                return Err(PyValueError::new_err(format!(
                    "out has shape {:?}, expected ({n}, {h}, {w}, 3)",
                    o.shape()
                )))
            }
            None => PyArray4::zeros(py, [n, h, w, 3], false),
        };
        {
            let mut rw = out.readwrite();
            let buf = rw.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
            let inner = &mut self.inner;
            py.detach(|| inner.render_into(tile_size, highlight, buf));
        }
        Ok(out)
    }

    /// Minigrid's encoding of the cell each agent faces, (num_envs, 3) uint8 (type, colour,
    /// state); fills `out` if given.
    #[pyo3(signature = (out=None))]
    fn front_cells<'py>(
        &self,
        py: Python<'py>,
        out: Option<Bound<'py, PyArray2<u8>>>,
    ) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let n = self.inner.len();
        let out = match out {
            Some(o) if o.shape() == [n, 3] => o,
            Some(o) => {
                return Err(PyValueError::new_err(format!(
                    "out has shape {:?}, expected ({n}, 3)",
                    o.shape()
                )))
            }
            None => PyArray2::zeros(py, [n, 3], false),
        };
        {
            let mut rw = out.readwrite();
            let buf = rw.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
            self.inner.front_cells(buf);
        }
        Ok(out)
    }

    /// Whether ended episodes reset within `step` (see the constructor's `autoreset`).
    #[getter]
    fn autoreset(&self) -> bool {
        self.inner.autoreset()
    }

    /// Why the bot failed on env `i` this episode (a message), or None.
    fn bot_error(&mut self, i: usize) -> PyResult<Option<String>> {
        if i >= self.inner.len() {
            return Err(PyIndexError::new_err(format!(
                "env index {i} out of range (num_envs = {})",
                self.inner.len()
            )));
        }
        Ok(self.inner.bot_error(i).map(|e| e.to_string()))
    }
}

impl PyVecEnv {
    fn with_missions(mut self, py: Python<'_>) -> PyResult<Self> {
        self.missions = PyList::new(py, self.missions())?.unbind();
        Ok(self)
    }

    fn obs_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("image", self.obs.bind(py))?;
        d.set_item("direction", self.directions.bind(py))?;
        d.set_item("mission", self.missions.bind(py))?;
        Ok(d)
    }
}

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PyRng>()?;
    m.add_class::<PyGridEnv>()?;
    m.add_class::<PyVecEnv>()?;
    m.add("BotError", m.py().get_type::<BotError>())?;
    m.add_function(wrap_pyfunction!(render_tile, m)?)?;
    m.add_function(wrap_pyfunction!(make, m)?)?;
    m.add_function(wrap_pyfunction!(level_ids, m)?)?;
    m.add_function(wrap_pyfunction!(solve_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    m.add_class::<dataset::PyDataset>()?;
    m.add("DatasetError", m.py().get_type::<dataset::DatasetError>())?;
    m.add_function(wrap_pyfunction!(dataset::parse_gen_args, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::generate_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::gen_dataset_main, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::finalize_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::part_shards, m)?)?;
    m.add_class::<tabletop_dataset::PyTabletopDataset>()?;
    m.add_class::<tabletop::PyTabletopEnv>()?;
    m.add_class::<tabletop::PyTabletopVecEnv>()?;
    m.add_class::<tabletop::PySnapshot>()?;
    m.add_function(wrap_pyfunction!(tabletop::tabletop_tasks, m)?)?;
    m.add_function(wrap_pyfunction!(tabletop::tabletop_instructions, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
