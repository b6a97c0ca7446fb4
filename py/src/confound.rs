//! The gridworld's confound for Python: `Confound` (the pairs, parsed by the core's one parser,
//! and the questions a scorer asks of them) and `level_goal` / `level_naming` (what a thesis
//! level's instruction names). No domain logic here: every answer is the core's.

use crate::args::read;
use gridworld::babyai::confound::{Attribute, Confound, THESIS_PAIRS};
use gridworld::babyai::levels::{level_config, level_naming as core_level_naming, named_goal};
use gridworld::{Color, ObjectType};
use numpy::{PyArray1, PyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// An attribute value as Python spells it: `("type", "key")` or `("colour", "red")`.
type Named = (&'static str, &'static str);

fn named(a: Attribute) -> Named {
    (a.attribute_name(), a.value_name())
}

/// `(attribute, value)` as an [`Attribute`]; the error names `what`.
fn attribute(goal: &(String, String), what: &str) -> PyResult<Attribute> {
    Attribute::named(&goal.0, &goal.1).map_err(|e| PyValueError::new_err(format!("{what}: {e}")))
}

/// The thesis' confound as a spec (`"key:red"`), exported as `THESIS_CONFOUND`.
pub fn thesis_spec() -> String {
    Confound::new(THESIS_PAIRS.to_vec(), false).expect("the thesis' pairs are valid").to_string()
}

/// Pairs as Python passes them (`[(type, colour), ...]`, either side first) parsed by the core;
/// the error says `confound:` and names the pair.
pub fn confound_from_pairs(pairs: &[(String, String)], decorrelate: bool) -> PyResult<Confound> {
    let names: Vec<[&str; 2]> = pairs.iter().map(|(a, b)| [a.as_str(), b.as_str()]).collect();
    Confound::from_names(&names, decorrelate).map_err(|e| PyValueError::new_err(format!("confound: {e}")))
}

/// Confounded `(type, colour)` pairs: keys are red and red objects are keys under `key:red`.
#[pyclass(name = "Confound", module = "nlgoals_rs", frozen, eq)]
#[derive(PartialEq)]
pub struct PyConfound {
    inner: Confound,
}

#[pymethods]
impl PyConfound {
    /// From `gen-dataset`'s spec (`"key:red,ball:green"`, `"none"`) or a list of pairs.
    #[new]
    fn new(pairs: &Bound<'_, PyAny>) -> PyResult<Self> {
        let inner = if let Ok(spec) = pairs.extract::<String>() {
            spec.parse().map_err(|e| PyValueError::new_err(format!("confound: {e}")))?
        } else {
            let pairs: Vec<(String, String)> = pairs.extract().map_err(|_| {
                PyValueError::new_err(
                    "confound: give a spec such as 'key:red' or a list of (type, colour) pairs",
                )
            })?;
            confound_from_pairs(&pairs, false)?
        };
        Ok(Self { inner })
    }

    /// The pairs, `(type, colour)` each.
    #[getter]
    fn pairs(&self) -> Vec<Named> {
        self.inner.names().into_iter().map(|[t, c]| (t, c)).collect()
    }

    /// The `--confound` spec (`"key:red"`, `"none"`).
    fn __str__(&self) -> String {
        self.inner.to_string()
    }

    fn __repr__(&self) -> String {
        // Specs hold names, commas and colons only: Python's quoting.
        format!("Confound('{}')", self.inner)
    }

    /// The `(attribute, value)`s that make an object the confound's when the instruction names
    /// `goal` (`("type", "key")`): a pair's other side where `goal` is one side, both sides of a
    /// pair it does not name.
    fn confounding(&self, goal: (String, String)) -> PyResult<Vec<Named>> {
        Ok(self.inner.confounding(attribute(&goal, "goal")?).into_iter().map(named).collect())
    }

    /// `(N,)` whether each faced cell (Minigrid encodings, `(N, 3)` uint8) holds a key, ball or
    /// box the confound owns when the instruction names `goal` (a goal object included).
    fn matches<'py>(
        &self,
        py: Python<'py>,
        goal: (String, String),
        cells: &Bound<'py, PyArray2<u8>>,
    ) -> PyResult<Bound<'py, PyArray1<bool>>> {
        let goal = attribute(&goal, "goal")?;
        let view = read(cells, "cells")?;
        if view.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!("cells: shape {:?} is not (N, 3)", view.shape())));
        }
        let array = view.as_array();
        let out: Vec<bool> = array
            .rows()
            .into_iter()
            .map(|cell| match (ObjectType::from_index(cell[0]), Color::from_index(cell[1])) {
                (Some(kind), Some(color)) => self.inner.matches(goal, kind, color),
                _ => false,
            })
            .collect();
        Ok(PyArray1::from_vec(py, out))
    }

    /// Whether instructions naming `a` and `b` name the two sides of one pair.
    fn twins(&self, a: (String, String), b: (String, String)) -> PyResult<bool> {
        Ok(self.inner.twins(attribute(&a, "a")?, attribute(&b, "b")?))
    }
}

/// What a level's instruction always names, `("type", "key")` or `("colour", "red")`; None where
/// it names no fixed attribute (every level but the thesis' `Custom-GoToObj{K,Bx,Bl}` and
/// `Custom-GoToColor{R,G,B}`).
#[pyfunction]
pub fn level_goal(level_id: &str) -> PyResult<Option<Named>> {
    let config = level_config(level_id).ok_or_else(|| {
        PyValueError::new_err(format!("unknown level id {level_id:?}; see nlgoals_rs.level_ids()"))
    })?;
    Ok(named_goal(&config.kind).map(named))
}

/// The level whose instruction always names `attribute` = `value` (see `level_goal`), or None.
#[pyfunction]
pub fn level_naming(attribute: String, value: String) -> PyResult<Option<&'static str>> {
    let goal = Attribute::named(&attribute, &value).map_err(PyValueError::new_err)?;
    Ok(core_level_naming(goal))
}
