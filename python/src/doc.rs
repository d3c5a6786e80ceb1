//! The library's result documents (docs/RESULTS.md) as Python dicts: the
//! same keys and nesting as the command's `--json`, by construction (the
//! one `Serialize` of each result, read back by Python's `json`).

use pyo3::prelude::*;
use pyo3::types::PyDict;

/// `value`'s document as a dict.
pub fn document<'py>(
    py: Python<'py>,
    value: &impl serde::Serialize,
) -> PyResult<Bound<'py, PyDict>> {
    let text = serde_json::to_string(value).map_err(crate::errors::value)?;
    Ok(py
        .import("json")?
        .call_method1("loads", (text,))?
        .cast_into::<PyDict>()?)
}
