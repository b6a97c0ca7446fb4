//! `nlgoals_rs.Dataset`: BabyAI episodes in MCAP shards, read and re-rendered in Rust, batches
//! decoded and rendered in parallel on the binding's pools.

use super::manifest_dict;
use crate::args::{check_output, read, Int};
use crate::error::data_err;
use crate::grid_env::check_tile_size;
use crate::pools::pool;
use numpy::ndarray::{Array1, Array2, Array4, Array5, ArrayD, IxDyn};
use numpy::{IntoPyArray, PyArray1, PyArray5, PyArrayMethods, PyReadonlyArray1, PyUntypedArrayMethods};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use rollout::babyai::render::{frame_shape, render_state};
use rollout::shard::ChunkBuffer;
use rollout::{DataError, Dataset, Episode};
use std::path::PathBuf;
use std::sync::Arc;

thread_local! {
    /// Per-thread tile caches and zstd context: rendering a tile from scratch (3x supersampled)
    /// costs far more than copying a cached one, so caches outlive batches.
    static WORKSPACE: std::cell::RefCell<(gridworld::Renderer, ChunkBuffer)> =
        std::cell::RefCell::new((gridworld::Renderer::new(), ChunkBuffer::default()));
}

/// `__reduce__`'s `(callable, (path, selection))`.
type Reduced<'py> = (Bound<'py, PyAny>, (String, Bound<'py, PyArray1<u32>>));

/// Which frames a batch holds.
#[derive(Clone, Copy, PartialEq)]
enum Frames {
    All,
    FirstLast,
}

/// Episodes of a generated dataset (a directory with `manifest.json`, or one shard), with
/// random access, filters and batched re-rendering. Picklable (re-opens by path) and fork-safe.
#[pyclass(module = "nlgoals_rs", name = "Dataset", frozen)]
pub struct PyDataset {
    inner: Arc<Dataset>,
    path: PathBuf,
    /// Global episode ids in this view.
    selection: Arc<Vec<u32>>,
}

impl PyDataset {
    fn global(&self, i: isize) -> PyResult<usize> {
        let n = self.selection.len() as isize;
        let j = if i < 0 { i + n } else { i };
        if !(0..n).contains(&j) {
            return Err(PyIndexError::new_err(format!("episode {i} out of range for a dataset of {n}")));
        }
        Ok(self.selection[j as usize] as usize)
    }

    fn view(&self, selection: Vec<u32>) -> Self {
        Self { inner: self.inner.clone(), path: self.path.clone(), selection: Arc::new(selection) }
    }

    fn globals(&self, indices: &PyReadonlyArray1<'_, i64>) -> PyResult<Vec<usize>> {
        indices.as_array().iter().map(|&i| self.global(i as isize)).collect()
    }
}

fn episode_dict<'py>(py: Python<'py>, ep: Episode) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    let (w, h, l) = (ep.width as usize, ep.height as usize, ep.len() + 1);
    d.set_item("split", &ep.split)?;
    d.set_item("index", ep.index)?;
    d.set_item("task", ep.task)?;
    d.set_item("level", &ep.level)?;
    d.set_item("seed", ep.seed)?;
    d.set_item("retries", ep.retries)?;
    d.set_item("mission", &ep.mission)?;
    d.set_item("paraphrase", if ep.paraphrase.is_empty() { None } else { Some(&ep.paraphrase) })?;
    d.set_item("success", ep.success)?;
    d.set_item("max_steps", ep.max_steps)?;
    d.set_item("post_action", ep.post_action)?;
    d.set_item("post_reward", ep.post_reward)?;
    let poses = Array2::from_shape_vec((l, 3), ep.poses).expect("validated");
    d.set_item("agent_pos", poses.slice(numpy::ndarray::s![.., 0..2]).to_owned().into_pyarray(py))?;
    d.set_item("agent_dir", poses.column(2).to_owned().into_pyarray(py))?;
    d.set_item("carrying", Array2::from_shape_vec((l, 3), ep.carrying).expect("validated").into_pyarray(py))?;
    let grids = Array4::from_shape_vec((l, w, h, 3), ep.grids).expect("validated");
    d.set_item("grids", grids.into_pyarray(py))?;
    d.set_item("actions", Array1::from_vec(ep.actions).into_pyarray(py))?;
    d.set_item("rewards", Array1::from_vec(ep.rewards).into_pyarray(py))?;
    Ok(d)
}

fn parse_frames(frames: &str) -> PyResult<Frames> {
    match frames {
        "all" => Ok(Frames::All),
        "first_last" => Ok(Frames::FirstLast),
        _ => Err(PyValueError::new_err(format!("frames must be 'all' or 'first_last', got {frames:?}"))),
    }
}

/// Decode the episodes `ids` on `pool`.
fn decode_all(pool: &rayon::ThreadPool, ds: &Dataset, ids: &[usize]) -> Result<Vec<Episode>, DataError> {
    pool.install(|| {
        ids.par_iter()
            .map(|&i| {
                let (s, k) = ds.locate(i).expect("checked");
                WORKSPACE.with_borrow_mut(|(_, buf)| ds.shards()[s].episode_with(k, buf))
            })
            .collect()
    })
}

#[pymethods]
impl PyDataset {
    /// Open a dataset directory (it must have `manifest.json`) or a single `.mcap` shard.
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let ds = py.detach(|| Dataset::open(&path)).map_err(|e| data_err(py, &e))?;
        let n = u32::try_from(ds.len()).map_err(|_| PyValueError::new_err("more than 2^32 episodes"))?;
        Ok(Self { inner: Arc::new(ds), path, selection: Arc::new((0..n).collect()) })
    }

    /// Re-open by path on unpickling (keeps the selection).
    #[staticmethod]
    fn _restore(py: Python<'_>, path: PathBuf, selection: PyReadonlyArray1<'_, u32>) -> PyResult<Self> {
        let ds = Self::new(py, path)?;
        let sel = selection.as_array().to_vec();
        if let Some(&bad) = sel.iter().find(|&&i| i as usize >= ds.inner.len()) {
            return Err(PyValueError::new_err(format!("episode {bad} is not in the dataset any more")));
        }
        Ok(ds.view(sel))
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<Reduced<'py>> {
        let py = slf.py();
        let this = slf.get();
        let restore = slf.get_type().getattr("_restore")?;
        let sel = Array1::from_vec(this.selection.to_vec()).into_pyarray(py);
        Ok((restore, (this.path.display().to_string(), sel)))
    }

    fn __len__(&self) -> usize {
        self.selection.len()
    }

    fn __repr__(&self) -> String {
        format!(
            "Dataset({:?}, {} of {} episodes)",
            self.path.display().to_string(),
            self.selection.len(),
            self.inner.len()
        )
    }

    /// Episode `i` as a dict: `grids` (L, W, H, 3) uint8 grid encodings of the L = length + 1
    /// states, `agent_pos` (L, 2), `agent_dir` (L,), `carrying` (L, 3), `actions` (length,),
    /// `rewards` (length,) float32, and `mission`, `paraphrase`, `level`, `task`, `seed`, `split`,
    /// `index`, `retries`, `success`, `max_steps`, `post_action`, `post_reward`.
    fn __getitem__<'py>(&self, py: Python<'py>, i: Int) -> PyResult<Bound<'py, PyDict>> {
        let g = self.global(i.get("index")?)?;
        let ep = py.detach(|| self.inner.episode(g)).map_err(|e| data_err(py, &e))?;
        episode_dict(py, ep)
    }

    /// The path it was opened from.
    #[getter]
    fn path(&self) -> String {
        self.path.display().to_string()
    }

    /// Task (level) names; task id = index.
    #[getter]
    fn tasks(&self) -> Vec<String> {
        self.inner.tasks().to_vec()
    }

    /// `manifest.json` as a dict (None for a single shard).
    #[getter]
    fn manifest<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        manifest_dict(py, &self.inner)
    }

    /// Per-episode columns of this view from the episode index (no decoding): `id` (global
    /// episode id), `split` (0 train, 1 val), `task`, `length` (actions), `success`.
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.selection.len();
        let (mut id, mut split, mut task, mut length, mut success) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for &g in self.selection.iter() {
            let (s, e) = self.inner.entry(g as usize).expect("selected");
            id.push(g as i64);
            split.push((s == "val") as u8);
            task.push(e.task as i64);
            length.push(e.length as i64);
            success.push(e.success);
        }
        let d = PyDict::new(py);
        d.set_item("id", id.into_pyarray(py))?;
        d.set_item("split", split.into_pyarray(py))?;
        d.set_item("task", task.into_pyarray(py))?;
        d.set_item("length", length.into_pyarray(py))?;
        d.set_item("success", success.into_pyarray(py))?;
        Ok(d)
    }

    /// A view with only the episodes of `split` ('train' or 'val'), of the given `levels` (names)
    /// and/or `tasks` (ids); filters combine.
    #[pyo3(signature = (split=None, levels=None, tasks=None))]
    fn filter(
        &self,
        split: Option<&str>,
        levels: Option<Vec<String>>,
        tasks: Option<Vec<Int>>,
    ) -> PyResult<Self> {
        let tasks: Option<Vec<u32>> = tasks
            .map(|t| {
                t.iter().enumerate().map(|(k, v)| v.get(&format!("tasks[{k}]"))).collect::<PyResult<_>>()
            })
            .transpose()?;
        if let Some(s) = split {
            if s != "train" && s != "val" {
                return Err(PyValueError::new_err(format!("split must be 'train' or 'val', got {s:?}")));
            }
        }
        let names = self.inner.tasks();
        let mut wanted: Option<Vec<bool>> = None;
        if let Some(levels) = levels {
            let mut w = vec![false; names.len()];
            for l in levels {
                let k = names.iter().position(|n| *n == l).ok_or_else(|| {
                    PyValueError::new_err(format!("level {l:?} is not in the dataset (tasks: {names:?})"))
                })?;
                w[k] = true;
            }
            wanted = Some(w);
        }
        if let Some(tasks) = tasks {
            let mut w = vec![false; names.len()];
            for t in tasks {
                *w.get_mut(t as usize).ok_or_else(|| {
                    PyValueError::new_err(format!("task {t} out of range ({} tasks)", names.len()))
                })? = true;
            }
            wanted = Some(match wanted {
                Some(prev) => prev.iter().zip(&w).map(|(a, b)| *a && *b).collect(),
                None => w,
            });
        }
        let sel = self
            .selection
            .iter()
            .copied()
            .filter(|&g| {
                let (s, e) = self.inner.entry(g as usize).expect("selected");
                split.is_none_or(|want| want == s) && wanted.as_ref().is_none_or(|w| w[e.task as usize])
            })
            .collect();
        Ok(self.view(sel))
    }

    /// The frames of episode `i` at `tile_size`, (L, H, W, 3) uint8, exactly Minigrid's full
    /// top-down render of each stored state.
    #[pyo3(signature = (i, tile_size=Int::of(28)))]
    fn render<'py>(&self, py: Python<'py>, i: Int, tile_size: Int) -> PyResult<Bound<'py, PyAny>> {
        let tile_size = tile_size.get("tile_size")?;
        check_tile_size(tile_size)?;
        let g = self.global(i.get("i")?)?;
        let ep = py.detach(|| self.inner.episode(g)).map_err(|e| data_err(py, &e))?;
        let (h, w) = frame_shape(&ep, tile_size);
        check_output(&[ep.len() + 1, h, w, 3], 1, &format!("render(tile_size={tile_size})"))?;
        let out = py.detach(|| {
            let mut r = gridworld::Renderer::new();
            let mut out = Vec::with_capacity((ep.len() + 1) * h * w * 3);
            for t in 0..=ep.len() {
                out.extend_from_slice(render_state(&mut r, &ep, t, tile_size));
            }
            out
        });
        let a = ArrayD::from_shape_vec(IxDyn(&[ep.len() + 1, h, w, 3]), out).expect("shape");
        Ok(a.into_pyarray(py).into_any())
    }

    /// A padded batch of episodes, decoded and rendered in parallel with the GIL released.
    ///
    /// `frames='all'`: S = the longest episode's state count; `frames` (B, S, H, W, 3) uint8,
    /// `directions`, `actions` (int64), `rewards` (float32) (B, S), each padded by repeating its
    /// last element, and `seq_lens` (B,). Per state t, `actions[t]` is the action taken in it; the
    /// final state's action is the bot's post-success action (`convention='reference'`, the
    /// thesis' layout) or -1 with reward 0 (`convention='states'`).
    /// `frames='first_last'`: `frames` (B, 2, H, W, 3), `directions` (B, 2), `seq_lens` all 2.
    /// Always: `task`, `index` (global id), `length` (B,) and `text` (list of B missions, or
    /// their paraphrases with `text='paraphrase'`). `out`: a C-contiguous uint8 array
    /// (B, S', H, W, 3) to render into (S' >= S, padding up to S'; 2 for 'first_last'), returned
    /// as `frames` — reusing one buffer saves the page faults of a fresh one per batch.
    /// `frame_size`: square frames of this many pixels for grids of any size (BabyAIPlay mixes
    /// 7x7 and 8x8): each episode at the largest tile size that fits, centred, black border
    /// (224: 8x8 grids at tile 28, 7x7 at tile 32); overrides `tile_size`.
    #[pyo3(signature = (indices, tile_size=Int::of(28), frames="all", convention="reference", text="mission", threads=Int::of(0), out=None, frame_size=None))]
    #[allow(clippy::too_many_arguments)]
    fn batch<'py>(
        &self,
        py: Python<'py>,
        indices: Bound<'py, PyArray1<i64>>,
        tile_size: Int,
        frames: &str,
        convention: &str,
        text: &str,
        threads: Int,
        out: Option<Bound<'py, PyArray5<u8>>>,
        frame_size: Option<Int>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let tile_size: usize = tile_size.get("tile_size")?;
        let threads: usize = threads.get("threads")?;
        let frame_size: Option<usize> = frame_size.map(|f| f.get("frame_size")).transpose()?;
        if let Some(fs) = frame_size {
            if !(1..=4096).contains(&fs) {
                return Err(PyValueError::new_err(format!("frame_size must be in 1..=4096, got {fs}")));
            }
        }
        check_tile_size(tile_size)?;
        let mode = parse_frames(frames)?;
        let reference = match convention {
            "reference" => true,
            "states" => false,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "convention must be 'reference' or 'states', got {convention:?}"
                )))
            }
        };
        let paraphrase = match text {
            "mission" => false,
            "paraphrase" => true,
            _ => {
                return Err(PyValueError::new_err(format!(
                    "text must be 'mission' or 'paraphrase', got {text:?}"
                )))
            }
        };
        let ids = self.globals(&read(&indices, "indices")?)?;
        if ids.is_empty() {
            return Err(PyValueError::new_err("indices is empty"));
        }
        let ds = self.inner.clone();
        let pool = pool(threads)?;
        let eps = py.detach(|| decode_all(&pool, &ds, &ids)).map_err(|e| data_err(py, &e))?;
        // Frame geometry: one tile size, or per episode the largest tile that fits `frame_size`.
        let tiles: Vec<usize> = match frame_size {
            None => vec![tile_size; eps.len()],
            Some(fs) => eps.iter().map(|e| fs / e.width.max(e.height) as usize).collect(),
        };
        if let Some((e, _)) = eps.iter().zip(&tiles).find(|(_, &t)| t == 0) {
            return Err(PyValueError::new_err(format!(
                "frame_size {} is smaller than the {}x{} grid of {}",
                frame_size.unwrap_or(0),
                e.width,
                e.height,
                e.level
            )));
        }
        let (h, w) = match frame_size {
            Some(fs) => (fs, fs),
            None => frame_shape(&eps[0], tile_size),
        };
        if let Some(e) = eps.iter().find(|e| frame_size.is_none() && frame_shape(e, tile_size) != (h, w)) {
            return Err(PyValueError::new_err(format!(
                "episodes of different grid sizes in one batch ({}x{} and {}x{}): pass frame_size, or filter by level",
                eps[0].width, eps[0].height, e.width, e.height
            )));
        }
        if paraphrase {
            if let Some(e) = eps.iter().find(|e| e.paraphrase.is_empty()) {
                return Err(PyValueError::new_err(format!(
                    "text='paraphrase' but episode {} has none: generate with --paraphrase",
                    e.index
                )));
            }
        }
        let b = eps.len();
        let mut s = match mode {
            Frames::All => eps.iter().map(|e| e.len() + 1).max().expect("nonempty"),
            Frames::FirstLast => 2,
        };
        let frame = h * w * 3;
        if out.is_none() {
            check_output(&[b, s, h, w, 3], 1, "batch frames")?;
        }
        if let Some(buf) = &out {
            let shape = buf.shape();
            let fits = shape.len() == 5
                && shape[0] == b
                && shape[2..] == [h, w, 3]
                && if mode == Frames::All { shape[1] >= s } else { shape[1] == 2 };
            if !fits {
                return Err(PyValueError::new_err(format!(
                    "out has shape {shape:?}; this batch needs ({b}, {}{s}, {h}, {w}, 3) uint8",
                    if mode == Frames::All { ">= " } else { "" }
                )));
            }
            if !buf.is_c_contiguous() {
                return Err(PyValueError::new_err("out must be C-contiguous"));
            }
            // Pad to the buffer's length.
            s = shape[1];
        }
        let fill = |px: &mut [u8]| {
            pool.install(|| {
                px.par_chunks_mut(s * frame).zip(eps.par_iter().zip(&tiles)).for_each(|(dst, (ep, &tile))| {
                    WORKSPACE.with_borrow_mut(|(r, _)| {
                        let state = |slot: usize| match mode {
                            Frames::All => slot.min(ep.len()),
                            Frames::FirstLast => [0, ep.len()][slot],
                        };
                        for slot in 0..s {
                            // Padding repeats the last frame: render it once, then copy.
                            if slot > 0 && state(slot - 1) == state(slot) {
                                dst.copy_within((slot - 1) * frame..slot * frame, slot * frame);
                            } else {
                                let (eh, ew) = frame_shape(ep, tile);
                                let target = &mut dst[slot * frame..(slot + 1) * frame];
                                blit(target, (h, w), render_state(r, ep, state(slot), tile), (eh, ew));
                            }
                        }
                    })
                })
            })
        };
        let d = PyDict::new(py);
        match out {
            Some(buf) => {
                {
                    let mut rw =
                        buf.try_readwrite().map_err(|e| PyValueError::new_err(format!("out: {e}")))?;
                    let slice =
                        rw.as_slice_mut().map_err(|_| PyValueError::new_err("out must be C-contiguous"))?;
                    py.detach(|| fill(slice));
                }
                d.set_item("frames", buf)?;
            }
            None => {
                let pixels = py.detach(|| {
                    let mut px = vec![0u8; b * s * frame];
                    fill(&mut px);
                    px
                });
                let px = Array5::from_shape_vec((b, s, h, w, 3), pixels).expect("shape");
                d.set_item("frames", px.into_pyarray(py))?;
            }
        }
        let mut dirs = Array2::<i64>::zeros((b, s));
        for (k, ep) in eps.iter().enumerate() {
            for slot in 0..s {
                let t = match mode {
                    Frames::All => slot.min(ep.len()),
                    Frames::FirstLast => [0, ep.len()][slot],
                };
                dirs[(k, slot)] = ep.pose(t)[2] as i64;
            }
        }
        d.set_item("directions", dirs.into_pyarray(py))?;
        if mode == Frames::All {
            let mut actions = Array2::<i64>::zeros((b, s));
            let mut rewards = Array2::<f32>::zeros((b, s));
            for (k, ep) in eps.iter().enumerate() {
                let last = if reference {
                    (ep.post_action.map_or(6, |a| a as i64), ep.post_reward.unwrap_or(0.0))
                } else {
                    (-1, 0.0)
                };
                for slot in 0..s {
                    let t = slot.min(ep.len());
                    (actions[(k, slot)], rewards[(k, slot)]) =
                        if t < ep.len() { (ep.actions[t] as i64, ep.rewards[t]) } else { last };
                }
            }
            d.set_item("actions", actions.into_pyarray(py))?;
            d.set_item("rewards", rewards.into_pyarray(py))?;
        }
        let lens: Vec<i64> = match mode {
            Frames::All => eps.iter().map(|e| e.len() as i64 + 1).collect(),
            Frames::FirstLast => vec![2; b],
        };
        d.set_item("seq_lens", lens.into_pyarray(py))?;
        d.set_item("length", eps.iter().map(|e| e.len() as i64).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("task", eps.iter().map(|e| e.task as i64).collect::<Vec<_>>().into_pyarray(py))?;
        d.set_item("index", ids.iter().map(|&i| i as i64).collect::<Vec<_>>().into_pyarray(py))?;
        let texts: Vec<&str> =
            eps.iter().map(|e| if paraphrase { e.paraphrase.as_str() } else { e.mission.as_str() }).collect();
        d.set_item("text", PyList::new(py, texts)?)?;
        Ok(d)
    }

    /// Check every shard's SHA-256 against the manifest (raises `DatasetError` on a mismatch).
    fn verify(&self, py: Python<'_>) -> PyResult<()> {
        py.detach(|| self.inner.verify()).map_err(|e| data_err(py, &e))
    }
}

/// Copy an `eh x ew` RGB frame into the centre of an `h x w` one, the border black.
fn blit(dst: &mut [u8], (h, w): (usize, usize), src: &[u8], (eh, ew): (usize, usize)) {
    if (eh, ew) == (h, w) {
        dst.copy_from_slice(src);
        return;
    }
    dst.fill(0);
    let (top, left) = ((h - eh) / 2, (w - ew) / 2);
    for y in 0..eh {
        let o = ((top + y) * w + left) * 3;
        dst[o..o + ew * 3].copy_from_slice(&src[y * ew * 3..(y + 1) * ew * 3]);
    }
}

/// The inverse of `episode_dict`: an episode from the dict `Dataset.__getitem__` returns. The
/// error names the field.
pub(crate) fn episode_from_dict(d: &Bound<'_, PyDict>) -> Result<Episode, String> {
    fn field<'py>(d: &Bound<'py, PyDict>, key: &str) -> Result<Bound<'py, PyAny>, String> {
        d.get_item(key).map_err(|e| format!("{key}: {e}"))?.ok_or_else(|| format!("no field {key:?}"))
    }
    fn get<'py, T: for<'a> FromPyObject<'a, 'py>>(
        d: &Bound<'py, PyDict>,
        key: &str,
        what: &str,
    ) -> Result<T, String> {
        field(d, key)?.extract().map_err(|_| format!("{key}: expected {what}"))
    }
    let grids: numpy::PyReadonlyArray4<'_, u8> = get(d, "grids", "a uint8 array (L, W, H, 3)")?;
    let pos: numpy::PyReadonlyArray2<'_, u8> = get(d, "agent_pos", "a uint8 array (L, 2)")?;
    let dir: PyReadonlyArray1<'_, u8> = get(d, "agent_dir", "a uint8 array (L,)")?;
    let carrying: numpy::PyReadonlyArray2<'_, u8> = get(d, "carrying", "a uint8 array (L, 3)")?;
    let actions: PyReadonlyArray1<'_, u8> = get(d, "actions", "a uint8 array (L - 1,)")?;
    let rewards: PyReadonlyArray1<'_, f32> = get(d, "rewards", "a float32 array (L - 1,)")?;
    let (g, p, di, c) = (grids.as_array(), pos.as_array(), dir.as_array(), carrying.as_array());
    let l = g.shape()[0];
    if g.shape()[3] != 3 || p.shape() != [l, 2] || di.len() != l || c.shape() != [l, 3] {
        return Err(format!(
            "states disagree: grids {:?}, agent_pos {:?}, agent_dir {:?}, carrying {:?} (expected L, W, H, 3 / L, 2 / L / L, 3)",
            g.shape(),
            p.shape(),
            di.shape(),
            c.shape()
        ));
    }
    let mut poses = Vec::with_capacity(l * 3);
    for t in 0..l {
        poses.extend([p[[t, 0]], p[[t, 1]], di[t]]);
    }
    let paraphrase: Option<String> = get(d, "paraphrase", "a string or None")?;
    let ep = Episode {
        index: get(d, "index", "an int")?,
        split: get(d, "split", "'train' or 'val'")?,
        task: get(d, "task", "an int")?,
        level: get(d, "level", "a level id")?,
        seed: get(d, "seed", "an int")?,
        retries: get(d, "retries", "an int")?,
        mission: get(d, "mission", "a string")?,
        paraphrase: paraphrase.unwrap_or_default(),
        width: g.shape()[1] as u32,
        height: g.shape()[2] as u32,
        max_steps: get(d, "max_steps", "an int")?,
        length: actions.len() as u32,
        grids: g.iter().copied().collect(),
        poses,
        carrying: c.iter().copied().collect(),
        actions: actions.as_array().to_vec(),
        rewards: rewards.as_array().to_vec(),
        success: get(d, "success", "a bool")?,
        post_action: get(d, "post_action", "an int or None")?,
        post_reward: get(d, "post_reward", "a float or None")?,
    };
    ep.validate()?;
    Ok(ep)
}
