//! The generation entry points the Python launcher (`python -m nlgoals.gen`, Ray) calls: the same
//! runs as `gen-dataset`, with the GIL released.

use crate::args::Int;
use crate::error::value_err;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rollout::GenConfig;
use std::path::PathBuf;

/// Parse `gen-dataset` flags (without the program name) into `(config, options)` dicts; a bad
/// flag raises ValueError with the CLI's usage message.
#[pyfunction]
pub fn parse_gen_args<'py>(
    py: Python<'py>,
    argv: Vec<String>,
) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyDict>)> {
    let args = rollout::cli::parse_generate_args(std::iter::once("gen-dataset".to_string()).chain(argv))
        .map_err(PyValueError::new_err)?;
    let config = args.config().map_err(PyValueError::new_err)?;
    let opts = PyDict::new(py);
    opts.set_item("out", args.out.as_ref().map(|p| p.display().to_string()))?;
    opts.set_item("resume", args.resume)?;
    opts.set_item("part", args.part)?;
    opts.set_item("num_parts", args.num_parts)?;
    opts.set_item("workers", args.workers)?;
    opts.set_item("quiet", args.quiet)?;
    let json = py.import("json")?.call_method1("loads", (config.to_json(),))?;
    Ok((json, opts))
}

fn config_from_json(config: &str) -> PyResult<GenConfig> {
    let c: GenConfig =
        serde_json::from_str(config).map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
    c.validate().map_err(|e| PyValueError::new_err(format!("config: {e}")))?;
    Ok(c)
}

/// Generate part `part` of `num_parts` of the dataset `config` (JSON, as from `parse_gen_args`)
/// into `out`, with the GIL released; returns the run report. Identical bytes to `gen-dataset`.
#[pyfunction]
#[pyo3(signature = (config, out, part=Int::of(0), num_parts=Int::of(1), workers=Int::of(0), resume=false))]
pub fn generate_dataset<'py>(
    py: Python<'py>,
    config: &str,
    out: PathBuf,
    part: Int,
    num_parts: Int,
    workers: Int,
    resume: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let (part, num_parts) = (part.get("part")?, num_parts.get("num_parts")?);
    let workers = workers.get("workers")?;
    let config = config_from_json(config)?;
    let opts = rollout::RunOptions { out, resume, part, num_parts, workers };
    let report = py.detach(|| rollout::run(&config, &opts, &|_| {})).map_err(value_err)?;
    let d = PyDict::new(py);
    d.set_item("written", report.written)?;
    d.set_item("kept", report.kept)?;
    d.set_item("episodes", report.episodes)?;
    d.set_item("complete", report.complete)?;
    Ok(d)
}

/// Check every shard in `out` and write its `manifest.json`; returns the manifest.
#[pyfunction]
pub fn finalize_dataset<'py>(py: Python<'py>, out: PathBuf) -> PyResult<Bound<'py, PyAny>> {
    let m = py.detach(|| rollout::finalize(&out)).map_err(value_err)?;
    let text = serde_json::to_string(&m).expect("manifest serialises");
    py.import("json")?.call_method1("loads", (text,))
}

/// The shard files of `part` of `num_parts` for `config` (JSON), in order.
#[pyfunction]
pub fn part_shards(config: &str, part: Int, num_parts: Int) -> PyResult<Vec<String>> {
    let (part, num_parts): (u32, u32) = (part.get("part")?, num_parts.get("num_parts")?);
    let config = config_from_json(config)?;
    if num_parts == 0 || part >= num_parts {
        return Err(PyValueError::new_err(format!("part {part} of {num_parts}: need 0 <= part < num_parts")));
    }
    Ok(rollout::dataset::part_shards(&config, part, num_parts).iter().map(|s| s.file_name()).collect())
}

/// Run `gen-dataset` with these flags (progress bar on stderr), with the GIL released; returns
/// the run report as `(written, kept, episodes, complete)`.
#[pyfunction]
pub fn gen_dataset_main(
    py: Python<'_>,
    argv: Vec<String>,
) -> PyResult<(Vec<String>, Vec<String>, u64, bool)> {
    let args = rollout::cli::parse_generate_args(std::iter::once("gen-dataset".to_string()).chain(argv))
        .map_err(PyValueError::new_err)?;
    let r = py.detach(|| rollout::cli::generate(&args)).map_err(PyValueError::new_err)?;
    Ok((r.written, r.kept, r.episodes, r.complete))
}

/// Rebuild the BabyAI dataset `config` (JSON, e.g. a manifest's `config`) into `out` from its
/// own episodes, given as the dicts `Dataset.__getitem__` returns (an import, e.g. from Minari):
/// each goes where the configuration's plan puts its (task, seed). Returns the run report.
/// Errors name the episode (its position in `episodes`) and the field.
#[pyfunction]
#[pyo3(signature = (config, out, episodes, workers=Int::of(0), resume=false))]
pub fn import_babyai_dataset<'py>(
    py: Python<'py>,
    config: &str,
    out: PathBuf,
    episodes: Vec<Bound<'py, PyDict>>,
    workers: Int,
    resume: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let workers = workers.get("workers")?;
    let config = config_from_json(config)?;
    let eps = episodes
        .iter()
        .enumerate()
        .map(|(k, d)| {
            super::babyai::episode_from_dict(d)
                .map_err(|e| PyValueError::new_err(format!("episodes[{k}]: {e}")))
        })
        .collect::<PyResult<Vec<_>>>()?;
    let opts = rollout::RunOptions { out, resume, part: 0, num_parts: 1, workers };
    let report = py.detach(|| rollout::import_babyai(&config, &opts, eps, &|_| {})).map_err(value_err)?;
    let d = PyDict::new(py);
    d.set_item("written", report.written)?;
    d.set_item("kept", report.kept)?;
    d.set_item("episodes", report.episodes)?;
    d.set_item("complete", report.complete)?;
    Ok(d)
}
