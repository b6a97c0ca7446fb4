//! `nlgoals_rs.TabletopEnv`, `TabletopVecEnv` and `TabletopSnapshot`: the CALVIN-like tabletop
//! (`crates/tabletop`, its `vec_env` for the seed streams, cameras and experts) with CALVIN's state
//! vectors as numpy arrays, the GIL released while the envs work.

use crate::args::{read, Int};
use crate::error::{describe_array, tabletop_err, value_err};
use crate::pools::pool;
use crate::rng::seed_u64;
use numpy::ndarray::{Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{IntoPyDict, PyDict};
use tabletop::oracle::{tasks_with, ContactSet, Part, Rules};
use tabletop::render::RgbdImage;
use tabletop::scene::Block;
use tabletop::scene::Scene;
use tabletop::vec_env::{CameraImages, EnvSlot, ImageBuffers, ObservationBuffers, VecEnv};
use tabletop::{Action, SceneInfo, Task, ROBOT_OBS, SCENE_OBS};

/// The most envs one `TabletopVecEnv` holds (as the BabyAI `VecEnv`): a mistyped count is an error,
/// not an allocation the machine cannot make.
const MAX_ENVS: usize = gridworld::babyai::vec_env::MAX_ENVS;

/// A task from its CALVIN name, or a ValueError naming it.
fn parse_scene(name: &str) -> PyResult<Scene> {
    Scene::from_name(name).ok_or_else(|| {
        PyValueError::new_err(format!(
            "scene must be one of 'A', 'B', 'C', 'D' (CALVIN's scenes), got {name:?}"
        ))
    })
}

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

    /// The lengths an action of this kind may have: absolute TCP actions take Euler angles (7)
    /// or a quaternion (8), as CALVIN's `cartesian_abs`.
    fn lens(self) -> &'static [usize] {
        match self {
            Kind::Relative => &[7],
            Kind::Absolute => &[7, 8],
            Kind::JointRelative | Kind::JointAbsolute => &[8],
        }
    }

    /// Checks that an action of `len` entries fits this kind.
    fn check_len(self, len: usize) -> PyResult<()> {
        if self.lens().contains(&len) {
            return Ok(());
        }
        let expected = self.lens().iter().map(usize::to_string).collect::<Vec<_>>().join(" or ");
        Err(PyValueError::new_err(format!(
            "action has {len} entries; expected {expected} for kind '{}'",
            self.name()
        )))
    }

    /// The action; `values` must have one of [`Kind::lens`] entries.
    fn action(self, values: &[f64]) -> Action {
        let seven = || <[f64; 7]>::try_from(values).expect("length checked");
        let eight = || <[f64; 8]>::try_from(values).expect("length checked");
        match self {
            Kind::Relative => Action::Relative(seven()),
            Kind::Absolute if values.len() == 8 => Action::AbsoluteQuaternion(eight()),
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
        PyTypeError::new_err(format!("{field} must be an array of floats, got {}", describe_array(obj)))
    })
}

/// A 1-D float vector (any array-like), or an error naming `field`.
fn vector(obj: &Bound<'_, PyAny>, field: &str) -> PyResult<Vec<f64>> {
    let arr = as_float_array(obj, field)?;
    let arr = arr
        .cast::<PyArray1<f64>>()
        .map_err(|_| PyValueError::new_err(format!("{field} must be 1-D, got {}", describe_array(&arr))))?;
    Ok(read(arr, field)?.as_array().to_vec())
}

/// The second dimension of an array-like, if it has one.
fn columns(obj: &Bound<'_, PyAny>) -> Option<usize> {
    let arr = as_float_array(obj, "actions").ok()?;
    let shape = arr.getattr("shape").ok()?.extract::<Vec<usize>>().ok()?;
    (shape.len() == 2).then(|| shape[1])
}

/// A `(rows, cols)` float matrix (any array-like), row-major, or an error naming `field`.
fn matrix(obj: &Bound<'_, PyAny>, field: &str, rows: usize, cols: usize) -> PyResult<Vec<f64>> {
    let arr = as_float_array(obj, field)?;
    let wrong = |arr: &Bound<'_, PyAny>| {
        PyValueError::new_err(format!(
            "{field} must have shape ({rows}, {cols}), got {}",
            describe_array(arr)
        ))
    };
    let arr2 = arr.cast::<PyArray2<f64>>().map_err(|_| wrong(&arr))?;
    if arr2.shape() != [rows, cols] {
        return Err(wrong(&arr));
    }
    Ok(read(arr2, field)?.as_array().iter().copied().collect())
}

/// The observation dict of one env: state vectors, and the camera images if observed.
fn observation_dict<'py>(py: Python<'py>, slot: &EnvSlot) -> PyResult<Bound<'py, PyDict>> {
    let o = slot.env().observation();
    let d = PyDict::new(py);
    d.set_item("robot_obs", PyArray1::from_slice(py, &o.robot_obs))?;
    d.set_item("scene_obs", PyArray1::from_slice(py, &o.scene_obs))?;
    if let Some(images) = slot.observed_images() {
        images_into(py, &d, images)?;
    }
    Ok(d)
}

/// Put the four images into `d` as fresh arrays.
fn images_into(py: Python<'_>, d: &Bound<'_, PyDict>, images: &CameraImages) -> PyResult<()> {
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

/// A contact partner as CALVIN's `(body, link)`: ("robot", link index), ("table", link name),
/// ("block_red", "base_link"), ("plane", "base_link").
fn part_pair(part: Part) -> (String, PyLinkName) {
    match part {
        Part::Ground => ("plane".into(), PyLinkName::Name("base_link")),
        Part::Robot(link) => ("robot".into(), PyLinkName::Index(link)),
        Part::Table(link) => ("table".into(), PyLinkName::Name(link.name())),
        Part::Block(b) => (format!("block_{}", b.name()), PyLinkName::Name("base_link")),
    }
}

/// A link as CALVIN names it: the robot's by PyBullet index, the others by name.
#[derive(IntoPyObject)]
enum PyLinkName {
    Index(u8),
    Name(&'static str),
}

fn contact_list(set: ContactSet) -> Vec<(String, PyLinkName)> {
    set.parts().map(part_pair).collect()
}

#[pymethods]
impl PySnapshot {
    /// CALVIN's `scene_info` layout of this snapshot: `movable_objects` (each block's
    /// `current_pos`, `current_orn` as quaternion x y z w, `current_lin_vel`, `current_ang_vel`,
    /// `contacts` as (body, link) pairs), `doors`, `buttons`, `switches`, `lights`, and the
    /// robot's `contacts`.
    fn scene_info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let i = &self.info;
        let d = PyDict::new(py);
        let movable = PyDict::new(py);
        for b in Block::ALL {
            let o = i.block(b);
            let q = o.orn.quaternion();
            let m = PyDict::new(py);
            m.set_item("current_pos", o.pos.as_slice().to_vec())?;
            m.set_item("current_orn", vec![q.i, q.j, q.k, q.w])?;
            m.set_item("current_lin_vel", o.lin_vel.as_slice().to_vec())?;
            m.set_item("current_ang_vel", o.ang_vel.as_slice().to_vec())?;
            m.set_item("contacts", contact_list(o.contacts))?;
            movable.set_item(format!("block_{}", b.name()), m)?;
        }
        d.set_item("movable_objects", movable)?;
        let state = |key: &str, value: f64| -> PyResult<Bound<'py, PyDict>> {
            let s = PyDict::new(py);
            s.set_item(key, value)?;
            Ok(s)
        };
        let doors = PyDict::new(py);
        doors.set_item("base__slide", state("current_state", i.slide)?)?;
        doors.set_item("base__drawer", state("current_state", i.drawer)?)?;
        d.set_item("doors", doors)?;
        let button = state("joint_state", i.button)?;
        button.set_item("logical_state", u8::from(i.led))?;
        d.set_item("buttons", [("base__button", button)].into_py_dict(py)?)?;
        let switch = state("joint_state", i.switch)?;
        switch.set_item("logical_state", u8::from(i.lightbulb))?;
        d.set_item("switches", [("base__switch", switch)].into_py_dict(py)?)?;
        let lights = PyDict::new(py);
        lights.set_item("lightbulb", state("logical_state", f64::from(u8::from(i.lightbulb)))?)?;
        lights.set_item("led", state("logical_state", f64::from(u8::from(i.led)))?)?;
        d.set_item("lights", lights)?;
        d.set_item("robot_contacts", contact_list(i.robot_contacts))?;
        Ok(d)
    }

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
fn task_names(start: &SceneInfo, end: &SceneInfo, strict: bool) -> Vec<&'static str> {
    let rules = if strict { Rules::STRICT } else { Rules::CALVIN };
    tasks_with(start, end, &rules).iter().map(Task::name).collect()
}

/// CALVIN's 34 task names, in the oracle's fixed order (CALVIN's `task_to_id`).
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
    slot: EnvSlot,
}

#[pymethods]
impl PyTabletopEnv {
    /// `scene`: one of CALVIN's scenes, "A", "B", "C" or "D" (the default; also
    /// "calvin_scene_A" etc.).
    #[new]
    #[pyo3(signature = (cameras=false, scene="D"))]
    fn new(py: Python<'_>, cameras: bool, scene: &str) -> PyResult<Self> {
        let scene = parse_scene(scene)?;
        Ok(Self { slot: py.detach(|| EnvSlot::in_scene(cameras, scene)) })
    }

    /// CALVIN's name of the env's scene, e.g. "calvin_scene_D".
    #[getter]
    fn scene(&self) -> &'static str {
        self.slot.env().scene().name()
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
        observation_dict(py, &self.slot)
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
        observation_dict(py, &self.slot)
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
        observation_dict(py, &self.slot)
    }

    /// One control step (1/30 s). `kind`: `"relative"` (CALVIN's `rel_actions`: Δxyz, Δeuler in
    /// [-1, 1], scaled by 2 cm / 0.05 rad, and the gripper, > 0 opens; 7 entries), `"absolute"`
    /// (TCP position, Euler angles, gripper: 7 entries; or position, quaternion x y z w, gripper:
    /// 8, as CALVIN's `cartesian_abs`); `"joint_relative"` / `"joint_absolute"` (seven joint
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
        kind.check_len(values.len())?;
        let action = kind.action(&values);
        let slot = &mut self.slot;
        py.detach(|| slot.step(&action)).map_err(tabletop_err)?;
        observation_dict(py, &self.slot)
    }

    /// The current observation.
    fn observation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        observation_dict(py, &self.slot)
    }

    /// Both cameras' images of the current state, whether or not observations include them:
    /// `rgb_static`, `depth_static`, `rgb_gripper`, `depth_gripper`.
    fn render_cameras<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let slot = &mut self.slot;
        let images = py.detach(|| slot.render());
        let d = PyDict::new(py);
        images_into(py, &d, images)?;
        Ok(d)
    }

    /// The oracle's snapshot of the scene now.
    fn snapshot(&self) -> PySnapshot {
        PySnapshot { info: self.slot.env().scene_info() }
    }

    /// The tasks done from the snapshot `since` to `until` (default: now), CALVIN's names in
    /// `tabletop_tasks()` order (CALVIN's `get_task_info`).
    #[pyo3(signature = (since, until=None, strict=false))]
    fn completed_tasks(
        &self,
        since: PyRef<'_, PySnapshot>,
        until: Option<PyRef<'_, PySnapshot>>,
        strict: bool,
    ) -> Vec<&'static str> {
        let end = match until {
            Some(u) => u.info,
            None => self.slot.env().scene_info(),
        };
        task_names(&since.info, &end, strict)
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
        let action =
            self.slot.expert_action(task, replan).map_err(|e| PyValueError::new_err(format!("task: {e}")))?;
        Ok(action.map(|a| {
            let values: &[f64] = match &a {
                Action::Relative(v) | Action::Absolute(v) => v,
                Action::AbsoluteQuaternion(v) | Action::JointRelative(v) | Action::JointAbsolute(v) => v,
            };
            PyArray1::from_slice(py, values)
        }))
    }

    /// Whether observations include the camera images.
    #[getter]
    fn cameras(&self) -> bool {
        self.slot.cameras()
    }

    /// The seed of the last sampled start (`reset`, `reset_for_task`), or None before one.
    #[getter]
    fn seed(&self) -> Option<u64> {
        self.slot.seed()
    }

    fn __repr__(&self) -> String {
        let seed = self.slot.seed().map_or("None".to_string(), |s| s.to_string());
        let cameras = if self.slot.cameras() { "True" } else { "False" };
        format!("TabletopEnv(cameras={cameras}, seed={seed})")
    }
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
    /// Zeroed arrays for the observations of `vec`.
    fn new(vec: &VecEnv) -> Self {
        let n = vec.len();
        Self {
            robot: Array2::zeros((n, ROBOT_OBS)),
            scene: Array2::zeros((n, SCENE_OBS)),
            images: vec.image_shapes().map(|s| {
                let ((sh, sw), (gh, gw)) = (s.static_hw, s.gripper_hw);
                BatchImages {
                    rgb_static: Array4::zeros((n, sh, sw, 3)),
                    depth_static: Array3::zeros((n, sh, sw)),
                    rgb_gripper: Array4::zeros((n, gh, gw, 3)),
                    depth_gripper: Array3::zeros((n, gh, gw)),
                }
            }),
        }
    }

    /// The arrays as the vector env's output buffers.
    fn buffers(&mut self) -> ObservationBuffers<'_> {
        let contiguous = "fresh arrays are contiguous";
        ObservationBuffers {
            robot: self.robot.as_slice_mut().expect(contiguous),
            scene: self.scene.as_slice_mut().expect(contiguous),
            images: self.images.as_mut().map(|im| ImageBuffers {
                rgb_static: im.rgb_static.as_slice_mut().expect(contiguous),
                depth_static: im.depth_static.as_slice_mut().expect(contiguous),
                rgb_gripper: im.rgb_gripper.as_slice_mut().expect(contiguous),
                depth_gripper: im.depth_gripper.as_slice_mut().expect(contiguous),
            }),
        }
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

/// `num_envs` tabletops stepped together on the binding's pool of `threads`, with the GIL released.
///
/// Env `i` is exactly a `TabletopEnv` given the same calls (bit for bit): the constructor resets
/// env `i` with `seed + i` (or from its own OS-seeded stream). Observations are dicts of fresh
/// arrays with a leading `num_envs` axis: `robot_obs` (N, 15), `scene_obs` (N, 24), and with
/// `cameras=True` `rgb_static` (N, 200, 200, 3), `depth_static` (N, 200, 200), `rgb_gripper`
/// (N, 84, 84, 3), `depth_gripper` (N, 84, 84). No auto-reset: an env stays where it is until
/// `reset`. `threads` sizes the pool (0: one thread per core).
#[pyclass(module = "nlgoals_rs", name = "TabletopVecEnv")]
pub struct PyTabletopVecEnv {
    inner: VecEnv,
    threads: usize,
}

impl PyTabletopVecEnv {
    /// Run `work` on the envs on the pool with the GIL released; returns the observations it wrote.
    fn run<'py, F>(&mut self, py: Python<'py>, work: F) -> PyResult<Bound<'py, PyDict>>
    where
        F: FnOnce(&mut VecEnv, ObservationBuffers<'_>) -> Result<(), tabletop::vec_env::EnvFailure> + Send,
    {
        let pool = pool(self.threads)?;
        let mut batch = Batch::new(&self.inner);
        let inner = &mut self.inner;
        py.detach(|| pool.install(|| work(inner, batch.buffers()))).map_err(value_err)?;
        batch.into_dict(py)
    }

    fn check_len(&self, what: &str, len: usize) -> PyResult<()> {
        if len != self.inner.len() {
            return Err(PyValueError::new_err(format!(
                "{what} has length {len}, expected num_envs = {}",
                self.inner.len()
            )));
        }
        Ok(())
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
    #[pyo3(signature = (num_envs, cameras=false, seed=None, threads=Int::of(0), scene="D"))]
    fn new(
        py: Python<'_>,
        num_envs: Int,
        cameras: bool,
        seed: Option<&Bound<'_, PyAny>>,
        threads: Int,
        scene: &str,
    ) -> PyResult<Self> {
        let scene = parse_scene(scene)?;
        let num_envs: usize = num_envs.get("num_envs")?;
        let threads: usize = threads.get("threads")?;
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(PyValueError::new_err(format!(
                "num_envs must be at least 1 and at most {MAX_ENVS}, got {num_envs}"
            )));
        }
        let seeds = env_seeds(num_envs, seed, None)?;
        let pool = pool(threads)?;
        let inner = py.detach(|| pool.install(|| VecEnv::in_scene(num_envs, cameras, scene)));
        let mut this = Self { inner, threads };
        this.run(py, |vec, out| vec.reset(&seeds, out))?;
        Ok(this)
    }

    /// Number of envs.
    #[getter]
    fn num_envs(&self) -> usize {
        self.inner.len()
    }

    /// CALVIN's name of the envs' scene, e.g. "calvin_scene_D".
    #[getter]
    fn scene(&self) -> &'static str {
        self.inner.slots()[0].env().scene().name()
    }

    fn __len__(&self) -> usize {
        self.inner.len()
    }

    /// Whether observations include the camera images.
    #[getter]
    fn cameras(&self) -> bool {
        self.inner.cameras()
    }

    /// Each env's seed of its last sampled start.
    #[getter]
    fn seeds_used(&self) -> Vec<Option<u64>> {
        self.inner.slots().iter().map(EnvSlot::seed).collect()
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
        let seeds = env_seeds(self.inner.len(), seed, seeds)?;
        self.run(py, |vec, out| vec.reset(&seeds, out))
    }

    /// Reset env `i` to `robot_obs[i]` (N, 15) and `scene_obs[i]` (N, 24), in parallel (see
    /// `TabletopEnv.reset_to_state`). Returns the observations.
    fn reset_to_state<'py>(
        &mut self,
        py: Python<'py>,
        robot_obs: &Bound<'py, PyAny>,
        scene_obs: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let n = self.inner.len();
        let r = matrix(robot_obs, "robot_obs", n, ROBOT_OBS)?;
        let s = matrix(scene_obs, "scene_obs", n, SCENE_OBS)?;
        self.run(py, |vec, out| vec.reset_to_state(&r, &s, out))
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
        let n = self.inner.len();
        let k = match kind.lens() {
            [k] => *k,
            // Absolute actions: the array's columns say Euler (7) or quaternion (8).
            lens => columns(actions).filter(|c| lens.contains(c)).unwrap_or(lens[0]),
        };
        let values = matrix(actions, "actions", n, k)?;
        if let Some(j) = values.iter().position(|v| !v.is_finite()) {
            let (i, c) = (j / k, j % k);
            return Err(PyValueError::new_err(format!(
                "env {i} (actions[{i}]): action[{c}] is {}; it must be finite",
                values[j]
            )));
        }
        let acts: Vec<Action> = values.chunks_exact(k).map(|a| kind.action(a)).collect();
        self.run(py, |vec, out| vec.step(&acts, out))
    }

    /// The current observations.
    fn observation<'py>(&mut self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        self.run(py, |vec, out| {
            vec.observe(out);
            Ok(())
        })
    }

    /// Every env's oracle snapshot now.
    fn snapshots(&self) -> Vec<PySnapshot> {
        self.inner.scene_infos().into_iter().map(|info| PySnapshot { info }).collect()
    }

    /// For each env, the tasks done from `since[i]` (a `snapshots()` entry) to now.
    #[pyo3(signature = (since, strict=false))]
    fn completed_tasks(
        &self,
        since: Vec<PyRef<'_, PySnapshot>>,
        strict: bool,
    ) -> PyResult<Vec<Vec<&'static str>>> {
        self.check_len("since", since.len())?;
        let infos = self.inner.scene_infos();
        Ok(infos.iter().zip(&since).map(|(now, s)| task_names(&s.info, now, strict)).collect())
    }

    fn __repr__(&self) -> String {
        let cameras = if self.inner.cameras() { "True" } else { "False" };
        format!("TabletopVecEnv(num_envs={}, cameras={cameras})", self.inner.len())
    }
}
