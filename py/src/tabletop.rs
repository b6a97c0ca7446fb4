//! `nlgoals_rs.TabletopEnv`, `TabletopVecEnv` and `TabletopSnapshot`: the CALVIN-like tabletop
//! (`crates/tabletop`) with CALVIN's state vectors, optional RGB-D cameras, the 34-task oracle and
//! the scripted experts.
//!
//! A [`Slot`] is one env with what the binding keeps beside it (the seed stream of `reset()`
//! without a seed, camera buffers, the running expert); `TabletopEnv` holds one, `TabletopVecEnv`
//! many, stepped on its own rayon pool. Both run exactly the same code per env, so a vector env is
//! bit for bit a row of single envs.

use nprandom::NpRandom;
use numpy::ndarray::{Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict};
use rayon::prelude::*;
use std::sync::Arc;
use tabletop::expert::{prepare_start, Expert};
use tabletop::render::{RgbdImage, Triangle};
use tabletop::{Action, SceneInfo, TabletopEnv, TabletopError, Task};

/// Length of CALVIN's `robot_obs`.
const ROBOT_OBS: usize = 15;
/// Length of CALVIN's `scene_obs`.
const SCENE_OBS: usize = 24;

fn tabletop_err(e: TabletopError) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A task from its CALVIN name, or a ValueError naming it.
fn parse_task(name: &str) -> PyResult<Task> {
    Task::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!("task: unknown task {name:?}; see nlgoals_rs.tabletop_tasks()"))
    })
}

/// The four action formats by their Python names, and how many entries each takes.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Relative,
    Absolute,
    JointRelative,
    JointAbsolute,
}

impl Kind {
    fn parse(kind: &str) -> PyResult<Kind> {
        match kind {
            "relative" => Ok(Kind::Relative),
            "absolute" => Ok(Kind::Absolute),
            "joint_relative" => Ok(Kind::JointRelative),
            "joint_absolute" => Ok(Kind::JointAbsolute),
            _ => Err(PyValueError::new_err(format!(
                "kind must be 'relative', 'absolute', 'joint_relative' or 'joint_absolute', got {kind:?}"
            ))),
        }
    }

    fn name(self) -> &'static str {
        match self {
            Kind::Relative => "relative",
            Kind::Absolute => "absolute",
            Kind::JointRelative => "joint_relative",
            Kind::JointAbsolute => "joint_absolute",
        }
    }

    fn len(self) -> usize {
        match self {
            Kind::Relative | Kind::Absolute => 7,
            Kind::JointRelative | Kind::JointAbsolute => 8,
        }
    }

    /// The action; `values` must have [`Kind::len`] entries.
    fn action(self, values: &[f64]) -> Action {
        let seven = || <[f64; 7]>::try_from(values).expect("length checked");
        let eight = || <[f64; 8]>::try_from(values).expect("length checked");
        match self {
            Kind::Relative => Action::Relative(seven()),
            Kind::Absolute => Action::Absolute(seven()),
            Kind::JointRelative => Action::JointRelative(eight()),
            Kind::JointAbsolute => Action::JointAbsolute(eight()),
        }
    }
}

/// `obj` as float64 through `numpy.asarray`, or a TypeError naming `field`.
fn as_float_array<'py>(obj: &Bound<'py, PyAny>, field: &str) -> PyResult<Bound<'py, PyAny>> {
    let np = PyModule::import(obj.py(), "numpy")?;
    np.call_method1("asarray", (obj, "float64")).map_err(|_| {
        PyTypeError::new_err(format!(
            "{field} must be an array of floats, got {}",
            super::describe_array(obj)
        ))
    })
}

/// A 1-D float vector (any array-like), or an error naming `field`.
fn vector(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Vec<f64>> {
    let arr = as_float_array(obj, field)?;
    let arr = arr.cast::<PyArray1<f64>>().map_err(|_| {
        PyValueError::new_err(format!("{field} must be 1-D, got {}", super::describe_array(&arr)))
    })?;
    Ok(arr.readonly().as_array().to_vec())
}

/// A `(rows, cols)` float matrix (any array-like), row-major, or an error naming `field`.
fn matrix(obj: &Bound<'_, PyAny>, field: &str, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let arr = as_float_array(obj, field)?;
    let wrong = |arr: &Bound<'_, PyAny>| {
        PyValueError::new_err(format!(
            "{field} must have shape ({rows}, {cols}), got {}",
            super::describe_array(arr)
        ))
    };
    let arr2 = arr.cast::<PyArray2<f64>>().map_err(|_| wrong(&arr))?;
    if arr2.shape() != [rows, cols] {
        return Err(wrong(&arr));
    }
    Ok(arr2.readonly().as_array().iter().copied().collect())
}

/// A seed in 0..2**64 (a Python or numpy int), or an error naming `what`.
fn seed_u64(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<u64> {
    if !obj.is_instance_of::<PyBool>() {
        if let Ok(s) = obj.extract::<u64>() {
            return Ok(s);
        }
        if obj.call_method0("__index__").is_ok() {
            return Err(PyValueError::new_err(format!("{what} must be in 0..2**64, got {obj}")));
        }
    }
    Err(PyTypeError::new_err(format!("{what} must be a non-negative int, got {}", obj.repr()?)))
}

/// A seed from the OS's randomness (std's hasher keys), for envs never given one.
fn entropy() -> u64 {
    use std::hash::BuildHasher;
    std::collections::hash_map::RandomState::new().hash_one(std::process::id())
}

/// The stream `reset()` without a seed draws from after a reset with `seed` (kept apart from
/// the sampling stream of `seed` itself).
fn seed_stream(seed: u64) -> NpRandom {
    NpRandom::from_seed((1u128 << 64) | u128::from(seed))
}

/// Camera buffers, reused from frame to frame.
struct Images {
    triangles: Vec<Triangle>,
    static_image: RgbdImage,
    gripper_image: RgbdImage,
}

impl Images {
    fn new() -> Self {
        // `render` sizes each image for its camera on the first frame.
        Self {
            triangles: Vec::new(),
            static_image: RgbdImage::new(0, 0),
            gripper_image: RgbdImage::new(0, 0),
        }
    }

    fn render(&mut self, env: &TabletopEnv) {
        env.world().render_cameras(&mut self.triangles, &mut self.static_image, &mut self.gripper_image);
    }
}

/// One env with what the binding keeps beside it.
struct Slot {
    env: TabletopEnv,
    /// Where `reset()` without a seed draws its seed.
    seeds: NpRandom,
    /// The seed of the last sampled start.
    seed: Option<u64>,
    /// Whether observations include the cameras (rendered after every reset and step).
    cameras: bool,
    images: Option<Box<Images>>,
    /// The expert `expert_action` follows, until a reset or another task.
    expert: Option<Expert>,
}

impl Slot {
    fn new(cameras: bool) -> Self {
        let mut slot = Self {
            env: TabletopEnv::new(),
            seeds: seed_stream(entropy()),
            seed: None,
            cameras,
            images: None,
            expert: None,
        };
        slot.observed();
        slot
    }

    /// Render the cameras now (allocating their buffers on first use).
    fn render(&mut self) -> &Images {
        let images = self.images.get_or_insert_with(|| Box::new(Images::new()));
        images.render(&self.env);
        images
    }

    /// After the state changed: render if observations include the cameras.
    fn observed(&mut self) {
        if self.cameras {
            self.render();
        }
    }

    /// The seed for a reset: `seed` (which restarts the stream), or the stream's next one.
    fn next_seed(&mut self, seed: Option<u64>) -> u64 {
        match seed {
            Some(s) => {
                self.seeds = seed_stream(s);
                s
            }
            None => self.seeds.integers(0, i64::MAX) as u64,
        }
    }

    fn reset(&mut self, seed: Option<u64>) -> Result<(), TabletopError> {
        let seed = self.next_seed(seed);
        self.env.reset(seed)?;
        self.restarted(Some(seed));
        Ok(())
    }

    fn reset_for_task(&mut self, task: Task, seed: Option<u64>) -> Result<(), TabletopError> {
        let seed = self.next_seed(seed);
        prepare_start(&mut self.env, task, seed)?;
        self.restarted(Some(seed));
        Ok(())
    }

    fn reset_to_state(&mut self, robot_obs: &[f64], scene_obs: &[f64]) -> Result<(), TabletopError> {
        self.env.reset_to_state(robot_obs, scene_obs)?;
        self.restarted(self.seed);
        Ok(())
    }

    fn restarted(&mut self, seed: Option<u64>) {
        self.seed = seed;
        self.expert = None;
        self.observed();
    }

    fn step(&mut self, action: &Action) -> Result<(), TabletopError> {
        self.env.step(action)?;
        self.observed();
        Ok(())
    }

    /// The observation dict: state vectors, and the camera images if observed.
    fn obs_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.env.observation();
        let d = PyDict::new(py);
        d.set_item("robot_obs", PyArray1::from_slice(py, &o.robot_obs))?;
        d.set_item("scene_obs", PyArray1::from_slice(py, &o.scene_obs))?;
        if let (true, Some(images)) = (self.cameras, &self.images) {
            images_into(py, &d, images)?;
        }
        Ok(d)
    }
}

/// Put the four images into `d` as fresh arrays.
fn images_into(py: Python<'_>, d: &Bound<'_, PyDict>, images: &Images) -> PyResult<()> {
    let rgb = |im: &RgbdImage| {
        Array3::from_shape_vec((im.height, im.width, 3), im.rgb.clone()).expect("rgb is height x width x 3")
    };
    let depth = |im: &RgbdImage| {
        Array2::from_shape_vec((im.height, im.width), im.depth.clone()).expect("depth is height x width")
    };
    d.set_item("rgb_static", rgb(&images.static_image).into_pyarray(py))?;
    d.set_item("depth_static", depth(&images.static_image).into_pyarray(py))?;
    d.set_item("rgb_gripper", rgb(&images.gripper_image).into_pyarray(py))?;
    d.set_item("depth_gripper", depth(&images.gripper_image).into_pyarray(py))?;
    Ok(())
}

/// What the oracle knows of the scene at one moment (block poses, velocities and contacts,
/// mechanism joints, lights, the robot's contacts). Opaque: pass it to `completed_tasks`.
#[pyclass(module = "nlgoals_rs", name = "TabletopSnapshot", frozen)]
#[derive(Clone)]
pub struct PySnapshot {
    info: SceneInfo,
}

#[pymethods]
impl PySnapshot {
    fn __repr__(&self) -> String {
        let i = &self.info;
        format!(
            "TabletopSnapshot(slide={:.3}, drawer={:.3}, button={:.3}, switch={:.3}, lightbulb={}, led={})",
            i.slide,
            i.drawer,
            i.button,
            i.switch,
            if i.lightbulb { "True" } else { "False" },
            if i.led { "True" } else { "False" }
        )
    }
}

/// CALVIN's names of the tasks done from `start` to `end`, in `tabletop_tasks()` order.
fn task_names(start: &SceneInfo, end: &SceneInfo) -> Vec<&'static str> {
    tabletop::tasks(start, end).iter().map(Task::name).collect()
}

/// CALVIN's 34 task names, in the oracle's fixed order.
#[pyfunction]
pub fn tabletop_tasks() -> Vec<&'static str> {
    Task::ALL.iter().map(|t| t.name()).collect()
}

/// A task's instructions: (its training phrasings, its held-out phrasing). The held-out one is
/// never used to annotate data, so conditioning on it at evaluation tests unseen wording.
#[pyfunction]
pub fn tabletop_instructions(task: &str) -> PyResult<(Vec<String>, String)> {
    let task = parse_task(task)?;
    Ok((tabletop::language::instructions(task), tabletop::language::held_out_instruction(task)))
}

/// The CALVIN-like tabletop (scene D: the Franka Panda, desk, drawer, sliding door, button/LED,
/// switch/bulb, three blocks) on rapier3d, with CALVIN's state vectors and action formats.
///
/// A new env has the blocks at CALVIN's evaluation spots. Observations are dicts of fresh numpy
/// arrays: `robot_obs` float64 (15,) (TCP position, Euler angles, gripper width, seven joints,
/// gripper command), `scene_obs` float64 (24,) (slide, drawer, button, switch, bulb, LED, then
/// each block's position and Euler angles: red, blue, pink), and with `cameras=True`
/// `rgb_static` uint8 (200, 200, 3), `depth_static` float32 (200, 200), `rgb_gripper` uint8
/// (84, 84, 3), `depth_gripper` float32 (84, 84) (eye-space depth in metres).
#[pyclass(module = "nlgoals_rs", name = "TabletopEnv")]
pub struct PyTabletopEnv {
    slot: Slot,
}

#[pymethods]
impl PyTabletopEnv {
    #[new]
    #[pyo3(signature = (cameras=false))]
    fn new(py: Python<'_>, cameras: bool) -> Self {
        Self { slot: py.detach(|| Slot::new(cameras)) }
    }

    /// A sampled start (CALVIN's §1.5: mechanisms closed, lights off, the arm at q0, each block on
    /// a random surface spot). `seed` makes it reproducible and restarts the seed stream; without
    /// it the next seed is drawn from that stream (seeded from the OS until a seed is given).
    /// Returns the observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let seed = seed.map(|s| seed_u64(s, "seed")).transpose()?;
        let slot = &mut self.slot;
        py.detach(|| slot.reset(seed)).map_err(tabletop_err)?;
        self.slot.obs_dict(py)
    }

    /// A start from which `task`'s scripted expert can work: the sampled start of `seed` (as
    /// `reset`), changed where the task needs it (the LED or bulb on to turn it off, the drawer
    /// or door open to close it, a block in the drawer to lift it from there, a block held for
    /// the place and stack tasks, one block on another to unstack). Returns the observation.
    #[pyo3(signature = (task, seed=None))]
    fn reset_for_task<'py>(
        &mut self,
        py: Python<'py>,
        task: &str,
        seed: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let task = parse_task(task)?;
        let seed = seed.map(|s| seed_u64(s, "seed")).transpose()?;
        let slot = &mut self.slot;
        py.detach(|| slot.reset_for_task(task, seed)).map_err(tabletop_err)?;
        self.slot.obs_dict(py)
    }

    /// Reset to CALVIN state vectors (as CALVIN's `reset(robot_obs, scene_obs)`): `robot_obs`
    /// (15,) sets the joints, gripper width and command (the TCP entries follow from the
    /// joints), `scene_obs` (24,) the mechanisms, lights and blocks; velocities zero, then one
    /// physics step. Returns the observation.
    fn reset_to_state<'py>(
        &mut self,
        py: Python<'py>,
        robot_obs: &Bound<'py, PyAny>,
        scene_obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (r, s) = (vector(robot_obs, "robot_obs")?, vector(scene_obs, "scene_obs")?);
        let slot = &mut self.slot;
        py.detach(|| slot.reset_to_state(&r, &s)).map_err(tabletop_err)?;
        self.slot.obs_dict(py)
    }

    /// One control step (1/30 s). `kind`: `"relative"` (CALVIN's `rel_actions`: Δxyz, Δeuler in
    /// [-1, 1], scaled by 2 cm / 0.05 rad, and the gripper, > 0 opens), `"absolute"` (TCP position,
    /// Euler angles, gripper), both 7 entries; `"joint_relative"` / `"joint_absolute"` (seven joint
    /// deltas or targets and the gripper, 8 entries, no IK). Returns the observation.
    #[pyo3(signature = (action, kind="relative"))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
        kind: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let kind = Kind::parse(kind)?;
        let values = vector(action, "action")?;
        if values.len() != kind.len() {
            return Err(PyValueError::new_err(format!(
                "action has {} entries; expected {} for kind '{}'",
                values.len(),
                kind.len(),
                kind.name()
            )));
        }
        let action = kind.action(&values);
        let slot = &mut self.slot;
        py.detach(|| slot.step(&action)).map_err(tabletop_err)?;
        self.slot.obs_dict(py)
    }

    /// The current observation.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.slot.obs_dict(py)
    }

    /// Both cameras' images of the current state, whether or not observations include them:
    /// `rgb_static`, `depth_static`, `rgb_gripper`, `depth_gripper`.
    fn render_cameras<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let slot = &mut self.slot;
        py.detach(|| {
            slot.render();
        });
        let d = PyDict::new(py);
        images_into(py, &d, self.slot.images.as_deref().expect("just rendered"))?;
        Ok(d)
    }

    /// The oracle's snapshot of the scene now.
    fn snapshot(&self) -> PySnapshot {
        PySnapshot { info: self.slot.env.scene_info() }
    }

    /// The tasks done from the snapshot `since` to `until` (default: now), CALVIN's names in
    /// `tabletop_tasks()` order (CALVIN's `get_task_info`).
    #[pyo3(signature = (since, until=None))]
    fn completed_tasks(
        &self,
        since: PyRef<'_, PySnapshot>,
        until: Option<PyRef<'_, PySnapshot>>,
    ) -> Vec<&'static str> {
        let end = match until {
            Some(u) => u.info,
            None => self.slot.env.scene_info(),
        };
        task_names(&since.info, &end)
    }

    /// The scripted expert's next relative action for `task` (float64 (7,), for
    /// `step(action, kind="relative")`), or None once its plan is done. The first call for a task
    /// (after a reset, after asking for another task, or with `replan=True`) plans from the current
    /// state; later calls follow that plan from wherever the arm is. Raises ValueError if the
    /// expert cannot start here (its precondition, e.g. the LED already on for `turn_on_led`).
    #[pyo3(signature = (task, replan=false))]
    fn expert_action<'py>(
        &mut self,
        py: Python<'py>,
        task: &str,
        replan: bool,
    ) -> PyResult<Option<Bound<'py, PyArray1<f64>>>> {
        let task = parse_task(task)?;
        let slot = &mut self.slot;
        let obs = slot.env.observation();
        let expert = match &mut slot.expert {
            Some(e) if e.task() == task && !replan => e,
            other => {
                let e = Expert::new(task, &obs, &slot.env.scene_info())
                    .map_err(|e| PyValueError::new_err(format!("task: {e}")))?;
                other.insert(e)
            }
        };
        Ok(expert.act(&obs).map(|a| {
            let values: &[f64] = match &a {
                Action::Relative(v) | Action::Absolute(v) => v,
                Action::JointRelative(v) | Action::JointAbsolute(v) => v,
            };
            PyArray1::from_slice(py, values)
        }))
    }

    /// Whether observations include the camera images.
    #[getter]
    fn cameras(&self) -> bool {
        self.slot.cameras
    }

    /// The seed of the last sampled start (`reset`, `reset_for_task`), or None before one.
    #[getter]
    fn seed(&self) -> Option<u64> {
        self.slot.seed
    }

    fn __repr__(&self) -> String {
        let seed = self.slot.seed.map_or("None".to_string(), |s| s.to_string());
        let cameras = if self.slot.cameras { "True" } else { "False" };
        format!("TabletopEnv(cameras={cameras}, seed={seed})")
    }
}

/// Where one env's observation goes in the batch arrays.
struct Row<'a> {
    robot: &'a mut [f64],
    scene: &'a mut [f64],
    images: Option<ImageRow<'a>>,
}

struct ImageRow<'a> {
    rgb_static: &'a mut [u8],
    depth_static: &'a mut [f32],
    rgb_gripper: &'a mut [u8],
    depth_gripper: &'a mut [f32],
}

impl Row<'_> {
    fn write(self, slot: &Slot) {
        let o = slot.env.observation();
        self.robot.copy_from_slice(&o.robot_obs);
        self.scene.copy_from_slice(&o.scene_obs);
        if let (Some(dst), Some(im)) = (self.images, &slot.images) {
            dst.rgb_static.copy_from_slice(&im.static_image.rgb);
            dst.depth_static.copy_from_slice(&im.static_image.depth);
            dst.rgb_gripper.copy_from_slice(&im.gripper_image.rgb);
            dst.depth_gripper.copy_from_slice(&im.gripper_image.depth);
        }
    }
}

/// (height, width) of the static and the gripper camera.
#[derive(Clone, Copy)]
struct ImageShapes {
    static_hw: (usize, usize),
    gripper_hw: (usize, usize),
}

/// A batch of camera images, as fresh arrays with a leading env axis.
struct BatchImages {
    rgb_static: Array4<u8>,
    depth_static: Array3<f32>,
    rgb_gripper: Array4<u8>,
    depth_gripper: Array3<f32>,
}

/// A batch of observations, as fresh arrays with a leading env axis.
struct Batch {
    robot: Array2<f64>,
    scene: Array2<f64>,
    images: Option<BatchImages>,
}

impl Batch {
    fn new(n: usize, shapes: Option<ImageShapes>) -> Self {
        Self {
            robot: Array2::zeros((n, ROBOT_OBS)),
            scene: Array2::zeros((n, SCENE_OBS)),
            images: shapes.map(|ImageShapes { static_hw: (sh, sw), gripper_hw: (gh, gw) }| BatchImages {
                rgb_static: Array4::zeros((n, sh, sw, 3)),
                depth_static: Array3::zeros((n, sh, sw)),
                rgb_gripper: Array4::zeros((n, gh, gw, 3)),
                depth_gripper: Array3::zeros((n, gh, gw)),
            }),
        }
    }

    /// One [`Row`] per env, borrowing the batch's arrays.
    fn rows(&mut self) -> Vec<Row<'_>> {
        let contiguous = "fresh arrays are contiguous";
        let robot = self.robot.as_slice_mut().expect(contiguous).chunks_mut(ROBOT_OBS);
        let scene = self.scene.as_slice_mut().expect(contiguous).chunks_mut(SCENE_OBS);
        let images: Box<dyn Iterator<Item = Option<ImageRow<'_>>>> = match &mut self.images {
            Some(im) => {
                let (_, sh, sw) = im.depth_static.dim();
                let (_, gh, gw) = im.depth_gripper.dim();
                Box::new(
                    im.rgb_static
                        .as_slice_mut()
                        .expect(contiguous)
                        .chunks_mut(sh * sw * 3)
                        .zip(im.depth_static.as_slice_mut().expect(contiguous).chunks_mut(sh * sw))
                        .zip(im.rgb_gripper.as_slice_mut().expect(contiguous).chunks_mut(gh * gw * 3))
                        .zip(im.depth_gripper.as_slice_mut().expect(contiguous).chunks_mut(gh * gw))
                        .map(|(((rgb_static, depth_static), rgb_gripper), depth_gripper)| {
                            Some(ImageRow { rgb_static, depth_static, rgb_gripper, depth_gripper })
                        }),
                )
            }
            None => Box::new(std::iter::repeat_with(|| None)),
        };
        robot.zip(scene).zip(images).map(|((robot, scene), images)| Row { robot, scene, images }).collect()
    }

    fn into_dict(self, py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("robot_obs", self.robot.into_pyarray(py))?;
        d.set_item("scene_obs", self.scene.into_pyarray(py))?;
        if let Some(im) = self.images {
            d.set_item("rgb_static", im.rgb_static.into_pyarray(py))?;
            d.set_item("depth_static", im.depth_static.into_pyarray(py))?;
            d.set_item("rgb_gripper", im.rgb_gripper.into_pyarray(py))?;
            d.set_item("depth_gripper", im.depth_gripper.into_pyarray(py))?;
        }
        Ok(d)
    }
}

/// `num_envs` tabletops stepped together on the object's own rayon pool, with the GIL released.
///
/// Env `i` is exactly a `TabletopEnv` given the same calls (bit for bit): the constructor resets
/// env `i` with `seed + i` (or from its own OS-seeded stream). Observations are dicts of fresh
/// arrays with a leading `num_envs` axis: `robot_obs` (N, 15), `scene_obs` (N, 24), and with
/// `cameras=True` `rgb_static` (N, 200, 200, 3), `depth_static` (N, 200, 200), `rgb_gripper`
/// (N, 84, 84, 3), `depth_gripper` (N, 84, 84). No auto-reset: an env stays where it is until
/// `reset`. `threads` sizes the pool (0: one thread per core); the pool belongs to this object and
/// is rebuilt in a forked child.
#[pyclass(module = "nlgoals_rs", name = "TabletopVecEnv")]
pub struct PyTabletopVecEnv {
    slots: Vec<Slot>,
    cameras: bool,
    shapes: Option<ImageShapes>,
    threads: usize,
    /// The pool and the process that built it: a forked child builds its own.
    pool: Option<(u32, Arc<rayon::ThreadPool>)>,
}

impl PyTabletopVecEnv {
    /// This object's pool, built on first use and again in a forked child (a pool made before a
    /// `fork` has no threads in the child). Called with the GIL held, so no Python thread forks
    /// meanwhile.
    fn pool(&mut self) -> PyResult<Arc<rayon::ThreadPool>> {
        let pid = std::process::id();
        if let Some((p, pool)) = &self.pool {
            if *p == pid {
                return Ok(pool.clone());
            }
        }
        if let Some(stale) = self.pool.take() {
            // The parent's pool: its threads do not exist here, and tearing it down could wait on
            // a lock one of them held at the fork. Leak it.
            std::mem::forget(stale);
        }
        let threads = self.threads;
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("tabletop-{i}"))
            .build()
            .map_err(|e| PyValueError::new_err(format!("threads={threads}: {e}")))?;
        let pool = Arc::new(pool);
        self.pool = Some((pid, pool.clone()));
        Ok(pool)
    }

    /// Run `work` on every env in parallel with the GIL released, then return every env's
    /// observation. The first failing env (lowest index) is reported.
    fn run<'py, F>(&mut self, py: Python<'py>, work: F) -> PyResult<Bound<'py, PyDict>>
    where
        F: Fn(usize, &mut Slot) -> Result<(), TabletopError> + Send + Sync,
    {
        let pool = self.pool()?;
        let mut batch = Batch::new(self.slots.len(), self.shapes.filter(|_| self.cameras));
        let slots = &mut self.slots;
        let results: Vec<Result<(), TabletopError>> = py.detach(|| {
            let rows = batch.rows();
            pool.install(|| {
                slots
                    .par_iter_mut()
                    .zip(rows)
                    .enumerate()
                    .map(|(i, (slot, row))| {
                        work(i, slot)?;
                        row.write(slot);
                        Ok(())
                    })
                    .collect()
            })
        });
        if let Some((i, e)) = results.into_iter().enumerate().find_map(|(i, r)| r.err().map(|e| (i, e))) {
            return Err(PyValueError::new_err(format!("env {i}: {e}")));
        }
        batch.into_dict(py)
    }

    fn check_len(&self, what: &str, len: usize) -> PyResult<()> {
        if len != self.slots.len() {
            return Err(PyValueError::new_err(format!(
                "{what} has length {len}, expected num_envs = {}",
                self.slots.len()
            )));
        }
        Ok(())
    }

    /// Per-env seeds from `seed` (env `i` gets `seed + i`) or `seeds`, or None for every env.
    fn seeds(
        &self,
        seed: Option<&Bound<'_, PyAny>>,
        seeds: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<Option<u64>>> {
        env_seeds(self.slots.len(), seed, seeds)
    }
}

/// Per-env seeds for `n` envs from `seed` (env `i` gets `seed + i`) or `seeds`, or None for every env.
fn env_seeds(
    n: usize,
    seed: Option<&Bound<'_, PyAny>>,
    seeds: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<Option<u64>>> {
    match (seed, seeds) {
        (Some(_), Some(_)) => Err(PyValueError::new_err("give seed or seeds, not both")),
        (Some(s), None) => {
            let s = seed_u64(s, "seed")?;
            (0..n as u64)
                .map(|i| {
                    s.checked_add(i).map(Some).ok_or_else(|| {
                        PyValueError::new_err(format!("seed + {i} (env {i}) exceeds 2**64 - 1"))
                    })
                })
                .collect()
        }
        (None, Some(list)) => {
            let list: Vec<Bound<'_, PyAny>> = list.try_iter()?.collect::<PyResult<_>>()?;
            if list.len() != n {
                return Err(PyValueError::new_err(format!(
                    "seeds has length {}, expected num_envs = {n}",
                    list.len()
                )));
            }
            list.iter().enumerate().map(|(i, s)| seed_u64(s, &format!("seeds[{i}]")).map(Some)).collect()
        }
        (None, None) => Ok(vec![None; n]),
    }
}

#[pymethods]
impl PyTabletopVecEnv {
    #[new]
    #[pyo3(signature = (num_envs, cameras=false, seed=None, threads=0))]
    fn new(
        py: Python<'_>,
        num_envs: usize,
        cameras: bool,
        seed: Option<&Bound<'_, PyAny>>,
        threads: usize,
    ) -> PyResult<Self> {
        if num_envs == 0 {
            return Err(PyValueError::new_err("num_envs must be at least 1, got 0"));
        }
        let seeds = env_seeds(num_envs, seed, None)?;
        let mut this = Self { slots: Vec::new(), cameras, shapes: None, threads, pool: None };
        let pool = this.pool()?;
        this.slots = py
            .detach(|| pool.install(|| (0..num_envs).into_par_iter().map(|_| Slot::new(cameras)).collect()));
        this.shapes = this.slots[0].images.as_ref().map(|im| ImageShapes {
            static_hw: (im.static_image.height, im.static_image.width),
            gripper_hw: (im.gripper_image.height, im.gripper_image.width),
        });
        this.run(py, |i, slot| slot.reset(seeds[i]))?;
        Ok(this)
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.slots.len()
    }

    fn __len__(&self) -> usize {
        self.slots.len()
    }

    /// Whether observations include the camera images.
    #[getter]
    fn cameras(&self) -> bool {
        self.cameras
    }

    /// Each env's seed of its last sampled start.
    #[getter]
    fn seeds_used(&self) -> Vec<Option<u64>> {
        self.slots.iter().map(|s| s.seed).collect()
    }

    /// Sampled starts for every env, in parallel: env `i` with `seed + i`, with `seeds[i]`, or
    /// (neither given) with the next seed of its own stream, as `TabletopEnv.reset`. Returns
    /// the observations.
    #[pyo3(signature = (seed=None, seeds=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seed: Option<&Bound<'py, PyAny>>,
        seeds: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let seeds = self.seeds(seed, seeds)?;
        self.run(py, |i, slot| slot.reset(seeds[i]))
    }

    /// Reset env `i` to `robot_obs[i]` (N, 15) and `scene_obs[i]` (N, 24), in parallel (see
    /// `TabletopEnv.reset_to_state`). Returns the observations.
    fn reset_to_state<'py>(
        &mut self,
        py: Python<'py>,
        robot_obs: &Bound<'py, PyAny>,
        scene_obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.slots.len();
        let r = matrix(robot_obs, "robot_obs", n, ROBOT_OBS)?;
        let s = matrix(scene_obs, "scene_obs", n, SCENE_OBS)?;
        self.run(py, |i, slot| {
            slot.reset_to_state(
                &r[i * ROBOT_OBS..(i + 1) * ROBOT_OBS],
                &s[i * SCENE_OBS..(i + 1) * SCENE_OBS],
            )
        })
    }

    /// Step env `i` with `actions[i]`, in parallel: float64 (N, 7) for the TCP kinds, (N, 8) for
    /// the joint kinds (see `TabletopEnv.step`). Every action is checked before any env moves.
    /// Returns the observations.
    #[pyo3(signature = (actions, kind="relative"))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        kind: &str,
    ) -> PyResult<Bound<'py, PyDict>> {
        let kind = Kind::parse(kind)?;
        let (n, k) = (self.slots.len(), kind.len());
        let values = matrix(actions, "actions", n, k)?;
        if let Some(j) = values.iter().position(|v| !v.is_finite()) {
            let (i, c) = (j / k, j % k);
            return Err(PyValueError::new_err(format!(
                "env {i} (actions[{i}]): action[{c}] is {}; it must be finite",
                values[j]
            )));
        }
        let acts: Vec<Action> = values.chunks_exact(k).map(|a| kind.action(a)).collect();
        self.run(py, |i, slot| slot.step(&acts[i]))
    }

    /// The current observations.
    fn observation<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.run(py, |_, _| Ok(()))
    }

    /// Every env's oracle snapshot now.
    fn snapshots(&self) -> Vec<PySnapshot> {
        self.slots.iter().map(|s| PySnapshot { info: s.env.scene_info() }).collect()
    }

    /// For each env, the tasks done from `since[i]` (a `snapshots()` entry) to now.
    fn completed_tasks(&self, since: Vec<PyRef<'_, PySnapshot>>) -> PyResult<Vec<Vec<&'static str>>> {
        self.check_len("since", since.len())?;
        Ok(self
            .slots
            .iter()
            .zip(&since)
            .map(|(slot, s)| task_names(&s.info, &slot.env.scene_info()))
            .collect())
    }

    fn __repr__(&self) -> String {
        let cameras = if self.cameras { "True" } else { "False" };
        format!("TabletopVecEnv(num_envs={}, cameras={cameras})", self.slots.len())
    }
}
