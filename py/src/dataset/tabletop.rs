//! `nlgoals_rs.TabletopDataset`: tabletop shards (play episodes or language windows) read in
//! Rust — the state/action columns as numpy arrays and any stored camera's frames.

use super::manifest_dict;
use crate::args::Int;
use crate::error::{data_err, DatasetError};
use numpy::ndarray::{Array1, Array2, ArrayD, IxDyn};
use numpy::IntoPyArray;
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rollout::shard::{ChunkBuffer, DataError};
use rollout::tabletop::{ACTION, CAMERAS, ROBOT_OBS, SCENE_OBS, TABLETOP_SCHEMA};
use rollout::{Dataset, TabletopRecord};
use std::path::PathBuf;
use std::sync::Arc;

/// Episodes of a tabletop dataset (a directory with `manifest.json`, or one shard).
/// Picklable: it re-opens by path.
#[pyclass(module = "nlgoals_rs", name = "TabletopDataset", frozen)]
pub struct PyTabletopDataset {
    inner: Arc<Dataset>,
    path: PathBuf,
}

impl PyTabletopDataset {
    fn locate(&self, i: isize) -> PyResult<(usize, usize)> {
        let n = self.inner.len() as isize;
        let j = if i < 0 { i + n } else { i };
        if !(0..n).contains(&j) {
            return Err(PyIndexError::new_err(format!("episode {i} out of range for a dataset of {n}")));
        }
        Ok(self.inner.locate(j as usize).expect("in range"))
    }
}

fn rows(values: Vec<f64>, width: usize) -> Array2<f64> {
    let n = values.len() / width;
    Array2::from_shape_vec((n, width), values).expect("validated lengths")
}

#[pymethods]
impl PyTabletopDataset {
    /// Open a tabletop dataset directory or shard; a BabyAI dataset is refused by name.
    #[new]
    fn new(py: Python<'_>, path: PathBuf) -> PyResult<Self> {
        let ds = py.detach(|| Dataset::open(&path)).map_err(|e| data_err(py, &e))?;
        if let Some(s) = ds.shards().iter().find(|s| s.episode_schema() != TABLETOP_SCHEMA) {
            return Err(DatasetError::new_err(format!(
                "{}: holds {} episodes, not tabletop ones (open it with nlgoals_rs.Dataset)",
                s.path().display(),
                s.episode_schema()
            )));
        }
        Ok(Self { inner: Arc::new(ds), path })
    }

    fn __reduce__<'py>(slf: &Bound<'py, Self>) -> PyResult<(Bound<'py, PyAny>, (String,))> {
        Ok((slf.get_type().into_any(), (slf.get().path.display().to_string(),)))
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    fn __repr__(&self) -> String {
        format!("TabletopDataset({:?}, {} episodes)", self.path.display().to_string(), self.inner.len())
    }

    /// Task names (`["play"]`, or the tabletop tasks of a language dataset); task id = index.
    #[getter]
    fn tasks(&self) -> Vec<String> {
        self.inner.tasks().to_vec()
    }

    /// `manifest.json` as a dict (None for a single shard); `statistics` holds the training
    /// split's normalisation statistics.
    #[getter]
    fn manifest<'py>(&self, py: Python<'py>) -> PyResult<Option<Bound<'py, PyAny>>> {
        manifest_dict(py, &self.inner)
    }

    /// Camera names stored in every shard (`rgb_static`, `depth_static`, `rgb_gripper`,
    /// `depth_gripper`, in that order).
    #[getter]
    fn cameras(&self) -> Vec<&'static str> {
        let topics = &self.inner.shards()[0].meta().image_topics;
        CAMERAS.iter().filter(|c| topics.iter().any(|t| t == c.1)).map(|c| c.0).collect()
    }

    /// Episode `i`: `robot_obs` (L, 15), `scene_obs` (L, 24) float64 for the L = length + 1
    /// states, `actions` and `rel_actions` (length, 7), `windows` (a list of dicts `start`, `end`
    /// (inclusive), `task`, `instruction`; play only), `attempts` (list of dicts `task`, `start`,
    /// `end`, `solved`), and `split`, `index`, `task`, `level`, `seed`, `retries`, `instruction`,
    /// `window_start`, `length`, `success`.
    fn __getitem__<'py>(&self, py: Python<'py>, i: Int) -> PyResult<Bound<'py, PyDict>> {
        let (s, k) = self.locate(i.get("index")?)?;
        let rec: TabletopRecord = py
            .detach(|| self.inner.shards()[s].record_with(k, &mut ChunkBuffer::default()))
            .map_err(|e| data_err(py, &e))?;
        let ep = rec.episode;
        let d = PyDict::new(py);
        d.set_item("split", &ep.split)?;
        d.set_item("index", ep.index)?;
        d.set_item("task", ep.task)?;
        d.set_item("level", &ep.level)?;
        d.set_item("seed", ep.seed)?;
        // Datasets from before scenes existed are all scene D.
        d.set_item("scene", if ep.scene.is_empty() { "calvin_scene_D" } else { ep.scene.as_str() })?;
        d.set_item("retries", ep.retries)?;
        d.set_item("instruction", &ep.instruction)?;
        d.set_item("window_start", ep.window_start)?;
        d.set_item("length", ep.length)?;
        d.set_item("success", ep.success)?;
        d.set_item("robot_obs", rows(ep.robot_obs, ROBOT_OBS).into_pyarray(py))?;
        d.set_item("scene_obs", rows(ep.scene_obs, SCENE_OBS).into_pyarray(py))?;
        d.set_item("actions", rows(ep.actions, ACTION).into_pyarray(py))?;
        d.set_item("rel_actions", rows(ep.rel_actions, ACTION).into_pyarray(py))?;
        let windows = PyList::empty(py);
        for a in 0..ep.ann_start.len() {
            let w = PyDict::new(py);
            w.set_item("start", ep.ann_start[a])?;
            w.set_item("end", ep.ann_end[a])?;
            w.set_item("task", &ep.ann_task[a])?;
            w.set_item("instruction", &ep.ann_instruction[a])?;
            windows.append(w)?;
        }
        d.set_item("windows", windows)?;
        let attempts = PyList::empty(py);
        for a in 0..ep.seg_task.len() {
            let w = PyDict::new(py);
            w.set_item("task", &ep.seg_task[a])?;
            w.set_item("start", ep.seg_start[a])?;
            w.set_item("end", ep.seg_end[a])?;
            w.set_item("solved", ep.seg_solved[a])?;
            attempts.append(w)?;
        }
        d.set_item("attempts", attempts)?;
        Ok(d)
    }

    /// Frames `start..stop` (default: all) of episode `i` from `camera`: (n, H, W, 3) uint8 for
    /// the RGB cameras, (n, H, W) float32 metres for the depth ones.
    #[pyo3(signature = (i, camera="rgb_static", start=Int::of(0), stop=None))]
    fn frames<'py>(
        &self,
        py: Python<'py>,
        i: Int,
        camera: &str,
        start: Int,
        stop: Option<Int>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let start: usize = start.get("start")?;
        let stop: Option<usize> = stop.map(|s| s.get("stop")).transpose()?;
        let (s, k) = self.locate(i.get("i")?)?;
        let Some(&(_, topic, _, _, _)) = CAMERAS.iter().find(|c| c.0 == camera) else {
            let names: Vec<_> = CAMERAS.iter().map(|c| c.0).collect();
            return Err(PyValueError::new_err(format!("camera {camera:?} is not one of {names:?}")));
        };
        if !self.cameras().contains(&camera) {
            return Err(PyValueError::new_err(format!(
                "camera {camera:?} is not stored in this dataset (stored: {:?})",
                self.cameras()
            )));
        }
        let states = self.inner.shards()[s].index()[k].length as usize + 1;
        let stop = stop.unwrap_or(states);
        if start > stop || stop > states {
            return Err(PyIndexError::new_err(format!(
                "frames {start}..{stop} out of range for an episode of {states} states"
            )));
        }
        let picked = py
            .detach(|| {
                self.inner.shards()[s].images_range(k, topic, start..stop, &mut ChunkBuffer::default())
            })
            .map_err(|e| data_err(py, &e))?;
        let (w, h) = picked.first().map_or((0, 0), |im| (im.width as usize, im.height as usize));
        let want = if camera.starts_with("rgb") { "rgb8" } else { "32FC1" };
        if let Some(im) = picked.iter().find(|im| im.encoding != want) {
            let e = DataError::new(
                self.inner.shards()[s].path(),
                None,
                format!("episode {k}: {topic} holds {} images, expected {want}", im.encoding),
            );
            return Err(data_err(py, &e));
        }
        if camera.starts_with("rgb") {
            let data: Vec<u8> = picked.iter().flat_map(|im| im.data.iter().copied()).collect();
            let a = ArrayD::from_shape_vec(IxDyn(&[picked.len(), h, w, 3]), data).expect("checked sizes");
            Ok(a.into_pyarray(py).into_any())
        } else {
            let data: Vec<f32> = picked
                .iter()
                .flat_map(|im| im.data.chunks_exact(4).map(|b| f32::from_le_bytes(b.try_into().expect("4"))))
                .collect();
            let a = ArrayD::from_shape_vec(IxDyn(&[picked.len(), h, w]), data).expect("checked sizes");
            Ok(a.into_pyarray(py).into_any())
        }
    }

    /// Per-episode columns from the episode index (no decoding): `split` (0 train, 1 val),
    /// `task`, `length` (actions).
    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len();
        let entries: Vec<_> = (0..n).map(|g| self.inner.entry(g).expect("in range")).collect();
        let d = PyDict::new(py);
        d.set_item(
            "split",
            Array1::from_iter(entries.iter().map(|(s, _)| (*s == "val") as u8)).into_pyarray(py),
        )?;
        d.set_item("task", Array1::from_iter(entries.iter().map(|(_, e)| e.task as i64)).into_pyarray(py))?;
        d.set_item(
            "length",
            Array1::from_iter(entries.iter().map(|(_, e)| e.length as i64)).into_pyarray(py),
        )?;
        Ok(d)
    }
}
