//! PyO3 bindings: the native module behind `nlgoals_rs`. The only crate that knows about Python.
//!
//! One module per concept: `rng` (`Rng`, seeds), `grid_env` (`GridEnv`, `render_tile`),
//! `levels` (`make`, `level_ids`, `solve_seeds`, `paraphrase_mission`), `confound` (`Confound`,
//! `GoalJudge`, `level_goal`, `level_naming`), `vec_env` (`VecEnv`), `dataset` (the
//! readers and generation), `tabletop` (the tabletop envs and oracle), `error` (exceptions)
//! and `pools` (the thread pools, fork-safe). This file only registers them.
//!
//! Conventions: every error names the argument or value at fault and becomes a Python exception;
//! calls that do real work release the GIL; arrays go out as numpy arrays of the documented shape.

#![warn(missing_docs)]

mod args;
mod confound;
mod dataset;
mod error;
mod grid_env;
mod levels;
mod pools;
mod rng;
mod tabletop;
mod vec_env;

use pyo3::prelude::*;

/// The native module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    pools::forget_pools_after_fork(py)?;
    m.add_class::<rng::PyRng>()?;
    m.add_class::<grid_env::PyGridEnv>()?;
    m.add_class::<vec_env::PyVecEnv>()?;
    m.add("BotError", py.get_type::<error::BotError>())?;
    m.add("DatasetError", py.get_type::<error::DatasetError>())?;
    m.add_function(wrap_pyfunction!(error::_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(grid_env::render_tile, m)?)?;
    m.add_function(wrap_pyfunction!(levels::make, m)?)?;
    m.add_function(wrap_pyfunction!(levels::level_ids, m)?)?;
    m.add_function(wrap_pyfunction!(levels::solve_seeds, m)?)?;
    m.add_function(wrap_pyfunction!(levels::paraphrase_mission, m)?)?;
    m.add_class::<confound::PyConfound>()?;
    m.add_class::<confound::PyGoalJudge>()?;
    m.add("THESIS_CONFOUND", confound::thesis_spec())?;
    m.add_function(wrap_pyfunction!(confound::level_goal, m)?)?;
    m.add_function(wrap_pyfunction!(confound::level_naming, m)?)?;
    m.add_class::<dataset::babyai::PyDataset>()?;
    m.add_class::<dataset::tabletop::PyTabletopDataset>()?;
    m.add_function(wrap_pyfunction!(dataset::generate::parse_gen_args, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::generate::generate_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::generate::gen_dataset_main, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::generate::finalize_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::generate::import_babyai_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(dataset::generate::part_shards, m)?)?;
    m.add_class::<tabletop::PyTabletopEnv>()?;
    m.add_class::<tabletop::PyTabletopVecEnv>()?;
    m.add_class::<tabletop::PySnapshot>()?;
    m.add_function(wrap_pyfunction!(tabletop::tabletop_tasks, m)?)?;
    m.add_function(wrap_pyfunction!(tabletop::tabletop_instructions, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
