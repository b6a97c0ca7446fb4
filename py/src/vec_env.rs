//! `nlgoals_rs.VecEnv`: the core's BabyAI `VecEnv` over numpy buffers it owns, stepped on the
//! binding's pool with the GIL released.

use crate::args::{check_output, read, write, Int};
use crate::error::env_err;
use crate::grid_env::check_tile_size;
use crate::levels::{level_setup, parse_bot_mode};
use crate::pools::pool;
use crate::rng::seed_u128;
use gridworld::babyai::vec_env::{StepBuffers, VecEnv};
use numpy::ndarray::{Dim, Dimension, IntoDimension};
use numpy::{Element, IntoPyArray, PyArray, PyArray1, PyArray2, PyArray4, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList, PyTuple};

/// `num_envs` copies of a BabyAI level stepped together in Rust across cores.
///
/// Auto-reset is gymnasium's *same-step* mode: when an episode ends, the env resets within the
/// same `step`; the returned observation is the new episode's first and the final one is in
/// `info["final_obs"]` (rows flagged by `info["_final_obs"]`). Env `i` is seeded `seed + i`.
/// The returned arrays are owned by the VecEnv and overwritten by the next call: copy to keep.
#[pyclass(module = "nlgoals_rs", name = "VecEnv")]
pub struct PyVecEnv {
    inner: VecEnv,
    obs: Py<PyArray4<u8>>,
    final_obs: Py<PyArray4<u8>>,
    directions: Py<PyArray1<i64>>,
    rewards: Py<PyArray1<f64>>,
    terminated: Py<PyArray1<bool>>,
    truncated: Py<PyArray1<bool>>,
    /// Current missions as a Python list, updated only where an episode restarted.
    missions: Py<PyList>,
    /// The last `step`'s actions, copied out of the caller's array (kept to reuse its capacity).
    actions: Vec<i64>,
}

#[pymethods]
impl PyVecEnv {
    #[new]
    #[pyo3(signature = (level_id, num_envs, seed=None, max_steps=None, agent_view_size=Int::of(7), done_actions=false,
                        confound=None, decorrelate=false, decorrelation="recolour", bot_mode="faithful",
                        autoreset=true))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        level_id: &str,
        num_envs: Int,
        seed: Option<&Bound<'_, PyAny>>,
        max_steps: Option<Int>,
        agent_view_size: Int,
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
        let num_envs = num_envs.get("num_envs")?;
        let v = options.agent_view_size;
        let seed = seed.map(seed_u128).transpose()?;
        let bot_mode = parse_bot_mode(bot_mode)?;
        let pool = pool(0)?;
        let mut inner =
            py.detach(|| pool.install(|| VecEnv::new(config, options, num_envs, seed))).map_err(env_err)?;
        inner.set_bot_mode(bot_mode);
        inner.set_autoreset(autoreset);
        Self {
            inner,
            obs: PyArray4::zeros(py, [num_envs, v, v, 3], false).unbind(),
            final_obs: PyArray4::zeros(py, [num_envs, v, v, 3], false).unbind(),
            directions: PyArray1::zeros(py, [num_envs], false).unbind(),
            rewards: PyArray1::zeros(py, [num_envs], false).unbind(),
            terminated: PyArray1::zeros(py, [num_envs], false).unbind(),
            truncated: PyArray1::zeros(py, [num_envs], false).unbind(),
            missions: PyList::empty(py).unbind(),
            actions: Vec::new(),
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
            let mut obs = write(self.obs.bind(py), "the obs['image'] buffer")?;
            let buf = obs.as_slice_mut().map_err(|_| PyValueError::new_err("obs buffer not contiguous"))?;
            let inner = &mut self.inner;
            let pool = pool(0)?;
            match (seed, seeds) {
                (Some(_), Some(_)) => return Err(PyValueError::new_err("give seed or seeds, not both")),
                (_, Some(seeds)) => {
                    py.detach(|| pool.install(|| inner.reset_seeds(&seeds, Some(buf)))).map_err(env_err)?
                }
                (seed, None) => {
                    py.detach(|| pool.install(|| inner.reset(seed, Some(buf)))).map_err(env_err)?
                }
            }
        }
        self.missions = PyList::new(py, self.missions())?.unbind();
        {
            let mut d = write(self.directions.bind(py), "the obs['direction'] buffer")?;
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
        actions: Bound<'py, PyArray1<i64>>,
    ) -> PyResult<Bound<'py, PyTuple>> {
        // Copied first: `actions` may be a view of one of the buffers written below (the
        // `direction` array, say).
        self.actions.clear();
        self.actions.extend_from_slice(read(&actions, "actions")?.as_slice()?);
        if self.actions.len() != self.inner.len() {
            return Err(PyValueError::new_err(format!(
                "actions has length {}, expected num_envs = {}",
                self.actions.len(),
                self.inner.len()
            )));
        }
        {
            let mut obs = write(self.obs.bind(py), "the obs['image'] buffer")?;
            let mut fin = write(self.final_obs.bind(py), "the final_obs buffer")?;
            let mut d = write(self.directions.bind(py), "the obs['direction'] buffer")?;
            let mut r = write(self.rewards.bind(py), "the rewards buffer")?;
            let mut te = write(self.terminated.bind(py), "the terminated buffer")?;
            let mut tr = write(self.truncated.bind(py), "the truncated buffer")?;
            let bufs = StepBuffers {
                obs: obs.as_slice_mut().expect("contiguous"),
                directions: d.as_slice_mut().expect("contiguous"),
                rewards: r.as_slice_mut().expect("contiguous"),
                terminated: te.as_slice_mut().expect("contiguous"),
                truncated: tr.as_slice_mut().expect("contiguous"),
                final_obs: fin.as_slice_mut().expect("contiguous"),
            };
            let (inner, acts) = (&mut self.inner, &self.actions);
            let pool = pool(0)?;
            py.detach(|| pool.install(|| inner.step(acts, bufs)))
                .map_err(|(i, e)| PyValueError::new_err(format!("env {i} (actions[{i}]): {e}")))?;
        }
        let obs = self.obs_dict(py)?;
        let info = PyDict::new(py);
        let ended: Vec<bool> = {
            let te = read(self.terminated.bind(py), "the terminated buffer")?;
            let tr = read(self.truncated.bind(py), "the truncated buffer")?;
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
            let mut w = write(&out, "out")?;
            let buf = w.as_slice_mut().map_err(|_| PyValueError::new_err("out must be contiguous"))?;
            let inner = &mut self.inner;
            let pool = pool(0)?;
            py.detach(|| pool.install(|| inner.bot_actions(buf)));
        }
        Ok(out)
    }

    /// Every env's full top-down frame, (num_envs, H, W, 3) uint8, rendered in parallel with the
    /// GIL released (Minigrid's `get_frame(highlight, tile_size)` per env). Fills `out` if given.
    #[pyo3(signature = (tile_size=Int::of(28), highlight=false, out=None))]
    fn render<'py>(
        &mut self,
        py: Python<'py>,
        tile_size: Int,
        highlight: bool,
        out: Option<Bound<'py, PyArray4<u8>>>,
    ) -> PyResult<Bound<'py, PyArray4<u8>>> {
        let tile_size = tile_size.get("tile_size")?;
        check_tile_size(tile_size)?;
        let n = self.inner.len();
        let (h, w) = self
            .inner
            .frame_shape(tile_size)
            .ok_or_else(|| PyValueError::new_err("envs differ in grid size"))?;
        if out.is_none() {
            check_output(&[n, h, w, 3], 1, &format!("render(tile_size={tile_size})"))?;
        }
        let out = out_or_zeros(py, out, [n, h, w, 3])?;
        {
            let mut rw = write(&out, "out")?;
            let buf = rw.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
            let inner = &mut self.inner;
            let pool = pool(0)?;
            py.detach(|| pool.install(|| inner.render_into(tile_size, highlight, buf)));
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
        let out = out_or_zeros(py, out, [n, 3])?;
        {
            let mut rw = write(&out, "out")?;
            let buf = rw.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
            self.inner.front_cells(buf);
        }
        Ok(out)
    }

    /// The grid position `(x, y)` of the cell each agent faces, (num_envs, 2) int64; fills `out`
    /// if given.
    #[pyo3(signature = (out=None))]
    fn front_positions<'py>(
        &self,
        py: Python<'py>,
        out: Option<Bound<'py, PyArray2<i64>>>,
    ) -> PyResult<Bound<'py, PyArray2<i64>>> {
        let n = self.inner.len();
        let out = out_or_zeros(py, out, [n, 2])?;
        {
            let mut rw = write(&out, "out")?;
            let buf = rw.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
            self.inner.front_positions(buf);
        }
        Ok(out)
    }

    /// Whether ended episodes reset within `step` (see the constructor's `autoreset`).
    #[getter]
    fn autoreset(&self) -> bool {
        self.inner.autoreset()
    }

    /// Why the bot failed on env `i` this episode (a message), or None.
    fn bot_error(&mut self, i: Int) -> PyResult<Option<String>> {
        let i: usize = i.get("i")?;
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
    /// Fill `missions` from the envs.
    fn with_missions(mut self, py: Python<'_>) -> PyResult<Self> {
        self.missions = PyList::new(py, self.missions())?.unbind();
        Ok(self)
    }

    /// The observation dict over the owned buffers.
    fn obs_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("image", self.obs.bind(py))?;
        d.set_item("direction", self.directions.bind(py))?;
        d.set_item("mission", self.missions.bind(py))?;
        Ok(d)
    }
}

/// `out` if it has shape `dims`, or a fresh zeroed array of that shape when `out` is None.
fn out_or_zeros<'py, T: Element, const N: usize>(
    py: Python<'py>,
    out: Option<Bound<'py, PyArray<T, Dim<[usize; N]>>>>,
    dims: [usize; N],
) -> PyResult<Bound<'py, PyArray<T, Dim<[usize; N]>>>>
where
    [usize; N]: IntoDimension<Dim = Dim<[usize; N]>>,
    Dim<[usize; N]>: Dimension,
{
    match out {
        Some(o) if o.shape() == dims => Ok(o),
        Some(o) => {
            let expected: Vec<String> = dims.iter().map(|d| d.to_string()).collect();
            Err(PyValueError::new_err(format!(
                "out has shape {:?}, expected ({})",
                o.shape(),
                expected.join(", ")
            )))
        }
        None => Ok(PyArray::zeros(py, dims, false)),
    }
}
