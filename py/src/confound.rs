//! The gridworld's confound for Python: `Confound` (the pairs, parsed by the core's one parser,
//! and the questions a scorer asks of them), `GoalJudge` (which faced cells hold a level's goal
//! and which its confound's) and `level_goal` / `level_naming` (what a thesis level's instruction
//! names). No domain logic here: every answer is the core's.

use crate::args::read;
use gridworld::babyai::confound::{Attribute, Confound, Named, THESIS_PAIRS};
use gridworld::babyai::levels::{level_config, level_naming as core_level_naming, named_goal};
use gridworld::{Color, ObjectType};
use numpy::{PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// An attribute value as Python spells it: `("type", "key")`, `("colour", "red")` or
/// `("position", "bottom-right")`.
type Pair = (&'static str, String);

/// A description as Python spells it: its attribute values, type then colour then position.
fn pairs_of(n: &Named) -> Vec<Pair> {
    n.attributes().into_iter().map(|a| (a.attribute_name(), a.value_name())).collect()
}

/// A description from `(attribute, value)` pairs (one pair alone is accepted too); the error
/// names `what`.
fn described(goal: &Bound<'_, PyAny>, what: &str) -> PyResult<Named> {
    let pairs: Vec<(String, String)> = match goal.extract::<(String, String)>() {
        Ok(one) => vec![one],
        Err(_) => goal.extract().map_err(|_| {
            PyValueError::new_err(format!(
                "{what}: give (attribute, value) pairs such as [(\"type\", \"key\")] or one pair"
            ))
        })?,
    };
    let attributes = pairs
        .iter()
        .map(|(a, v)| Attribute::named(a, v))
        .collect::<Result<Vec<_>, _>>()
        .map_err(|e| PyValueError::new_err(format!("{what}: {e}")))?;
    if attributes.is_empty() {
        return Err(PyValueError::new_err(format!("{what}: names nothing")));
    }
    Named::from_attributes(&attributes).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// The thesis' confound as a spec (`"key:red"`), exported as `THESIS_CONFOUND`.
pub fn thesis_spec() -> String {
    Confound::new(THESIS_PAIRS.to_vec(), false).expect("the thesis' pairs are valid").to_string()
}

/// Pairs as Python passes them (`[(type, colour), (look, region), ...]`, either side first)
/// parsed by the core; the error says `confound:` and names the pair.
pub fn confound_from_pairs(pairs: &[(String, String)], decorrelate: bool) -> PyResult<Confound> {
    let names: Vec<[&str; 2]> = pairs.iter().map(|(a, b)| [a.as_str(), b.as_str()]).collect();
    Confound::from_names(&names, decorrelate).map_err(|e| PyValueError::new_err(format!("confound: {e}")))
}

/// A faced cell: the look of what it holds (None: no object) and where it is.
type Faced = (Option<(ObjectType, Color)>, (i64, i64));

/// Faced cells, `(N, 3)` uint8 encodings and `(N, 2)` int64 positions, checked and zipped.
fn faced(cells: &Bound<'_, PyArray2<u8>>, positions: &Bound<'_, PyArray2<i64>>) -> PyResult<Vec<Faced>> {
    let cells = read(cells, "cells")?;
    let positions = read(positions, "positions")?;
    if cells.shape()[1] != 3 {
        return Err(PyValueError::new_err(format!("cells: shape {:?} is not (N, 3)", cells.shape())));
    }
    if positions.shape() != [cells.shape()[0], 2] {
        return Err(PyValueError::new_err(format!(
            "positions: shape {:?} is not (N, 2) for {} cells",
            positions.shape(),
            cells.shape()[0]
        )));
    }
    let (c, p) = (cells.as_array(), positions.as_array());
    Ok(c.rows()
        .into_iter()
        .zip(p.rows())
        .map(|(cell, pos)| {
            let look = ObjectType::from_index(cell[0]).zip(Color::from_index(cell[1]));
            (look, (pos[0], pos[1]))
        })
        .collect())
}

/// Confounded pairs: `key:red` (keys are red and red objects are keys), `ball:bottom-right`
/// (balls lie in the bottom-right quadrant and nothing else does).
#[pyclass(name = "Confound", module = "nlgoals_rs", frozen, eq)]
#[derive(PartialEq)]
pub struct PyConfound {
    inner: Confound,
}

#[pymethods]
impl PyConfound {
    /// From `gen-dataset`'s spec (`"key:red,red ball:bottom-right-corner"`, `"none"`) or a list of
    /// pairs.
    #[new]
    fn new(pairs: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner = if let Ok(spec) = pairs.extract::<String>() {
            spec.parse().map_err(|e| PyValueError::new_err(format!("confound: {e}")))?
        } else {
            let pairs: Vec<(String, String)> = pairs.extract().map_err(|_| {
                PyValueError::new_err(
                    "confound: give a spec such as 'key:red' or a list of (type, colour) / (look, region) pairs",
                )
            })?;
            confound_from_pairs(&pairs, false)?
        };
        Ok(Self { inner })
    }

    /// The pairs, `(type, colour)` each, then the placements, `(look, region)` each.
    #[getter]
    fn pairs(&self) -> Vec<(String, String)> {
        self.inner.names().into_iter().map(|[a, b]| (a, b)).collect()
    }

    /// The two sides of every pair, `(type, colour)` then `(look, region)`, each a list of
    /// `(attribute, value)` pairs.
    fn sides(&self) -> Vec<(Vec<Pair>, Vec<Pair>)> {
        self.inner.sides().map(|(a, b)| (pairs_of(&a), pairs_of(&b))).collect()
    }

    /// Whether a pair ties a look to a region (a scorer then needs the faced cells' positions).
    #[getter]
    fn has_positions(&self) -> bool {
        !self.inner.placements.is_empty()
    }

    /// The `--confound` spec (`"key:red"`, `"none"`).
    fn __str__(&self) -> String {
        self.inner.to_string()
    }

    fn __repr__(&self) -> String {
        // Specs hold names, spaces, hyphens, commas and colons only: Python's quoting.
        format!("Confound('{}')", self.inner)
    }

    /// What makes an object the confound's when the instruction names `goal` (`[("type",
    /// "key")]`): per pair, its other side where `goal` names one side, both sides of a pair it
    /// does not name. Each side is a list of `(attribute, value)` pairs.
    fn confounding(&self, goal: &Bound<'_, PyAny>) -> PyResult<Vec<Vec<Pair>>> {
        Ok(self.inner.confounding(&described(goal, "goal")?).iter().map(pairs_of).collect())
    }

    /// Whether instructions naming `a` and `b` name the two sides of one pair exactly.
    fn twins(&self, a: &Bound<'_, PyAny>, b: &Bound<'_, PyAny>) -> PyResult<bool> {
        Ok(self.inner.twins(&described(a, "a")?, &described(b, "b")?))
    }
}

/// What a level's goal is and what its confound is, judged on the cells an agent faces.
#[pyclass(name = "GoalJudge", module = "nlgoals_rs", frozen)]
pub struct PyGoalJudge {
    goal: Named,
    confound: Confound,
    room_size: i64,
}

#[pymethods]
impl PyGoalJudge {
    /// For `level_id` (one whose instruction names a fixed goal, see `level_goal`) under
    /// `confound`.
    #[new]
    fn new(level_id: &str, confound: &PyConfound) -> PyResult<Self> {
        let config = config_of(level_id)?;
        let goal = named_goal(&config.kind).ok_or_else(|| {
            PyValueError::new_err(format!("{level_id:?} names no fixed goal (type, colour or region)"))
        })?;
        Ok(Self { goal, confound: confound.inner.clone(), room_size: config.room_size })
    }

    /// What the level's instruction names, `(attribute, value)` pairs.
    #[getter]
    fn goal(&self) -> Vec<Pair> {
        pairs_of(&self.goal)
    }

    /// `(N,)` whether each faced cell (encodings `(N, 3)` uint8, positions `(N, 2)` int64) holds
    /// a key, ball or box the instruction names.
    fn goal_at<'py>(
        &self,
        py: Python<'py>,
        cells: &Bound<'py, PyArray2<u8>>,
        positions: &Bound<'py, PyArray2<i64>>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let out = faced(cells, positions)?
            .into_iter()
            .map(|(look, pos)| {
                look.is_some_and(|(kind, color)| {
                    matches!(kind, ObjectType::Key | ObjectType::Ball | ObjectType::Box)
                        && self.goal.fits(kind, color, pos, self.room_size)
                })
            })
            .collect();
        Ok(PyArray1::from_vec(py, out))
    }

    /// `(N,)` whether each faced cell holds a key, ball or box the confound owns for the level's
    /// goal (a goal object included: in the confounded env the red key is both).
    fn confound_at<'py>(
        &self,
        py: Python<'py>,
        cells: &Bound<'py, PyArray2<u8>>,
        positions: &Bound<'py, PyArray2<i64>>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let out = faced(cells, positions)?
            .into_iter()
            .map(|(look, pos)| {
                look.is_some_and(|(kind, color)| {
                    self.confound.matches(&self.goal, kind, color, pos, self.room_size)
                })
            })
            .collect();
        Ok(PyArray1::from_vec(py, out))
    }
}

fn config_of(level_id: &str) -> PyResult<gridworld::babyai::levels::LevelConfig> {
    level_config(level_id).ok_or_else(|| {
        PyValueError::new_err(format!("unknown level id {level_id:?}; see nlgoals_rs.level_ids()"))
    })
}

/// What a level's instruction always names, `(attribute, value)` pairs (`[("type", "key")]`,
/// `[("type", "ball"), ("colour", "red")]`, `[("position", "bottom-right")]`); None where it names
/// no fixed goal (every level but the thesis' `Custom-*` levels with a fixed goal).
#[pyfunction]
pub fn level_goal(level_id: &str) -> PyResult<Option<Vec<Pair>>> {
    Ok(named_goal(&config_of(level_id)?.kind).as_ref().map(pairs_of))
}

/// The level whose instruction always names exactly `goal` (`(attribute, value)` pairs, or one
/// pair), or None.
#[pyfunction]
pub fn level_naming(goal: &Bound<'_, PyAny>) -> PyResult<Option<&'static str>> {
    Ok(core_level_naming(&described(goal, "goal")?))
}
