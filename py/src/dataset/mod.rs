//! The dataset readers (`babyai`: `nlgoals_rs.Dataset`; `tabletop`: `nlgoals_rs.TabletopDataset`)
//! and the generation entry points the Python launcher calls (`generate`).

pub mod babyai;
pub mod generate;
pub mod tabletop;

use pyo3::prelude::*;
use rollout::Dataset;

/// A dataset's `manifest.json` as a Python dict (None for a single shard).
pub fn manifest_dict<'py>(py: Python<'py>, ds: &Dataset) -> PyResult<Option<Bound<'py, PyAny>>> {
    match ds.manifest() {
        None => Ok(None),
        Some(m) => {
            let text = serde_json::to_string(m).expect("manifest serialises");
            Ok(Some(py.import("json")?.call_method1("loads", (text,))?))
        }
    }
}
