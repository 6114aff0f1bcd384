//! The Python extension module `drcbf._drcbf`: a thin layer over the run-time path of the
//! `drcbf` library (systems declared as text, the controller builder by name, closed-loop
//! simulation, verification campaigns). The Python package `drcbf` re-exports it; see
//! `python/drcbf/_drcbf.pyi` for the API and `README.md` ("Python") for the commands.

mod campaign;
mod controller;
mod convert;
mod errors;
mod simulate;
mod system;

use pyo3::prelude::*;

/// Disturbance-rejection control barrier functions (DRCBF) for control-affine systems
/// ``x' = f(x) + g(x) u + d`` with unmatched disturbances: the Rust library ``drcbf``.
#[pymodule]
fn _drcbf(m: &Bound<'_, PyModule>) -> PyResult<()> {
    errors::register(m)?;
    m.add_class::<system::PySystem>()?;
    m.add_class::<controller::PyController>()?;
    m.add_class::<controller::PyIssClf>()?;
    m.add_class::<controller::PyPathClf>()?;
    m.add_class::<controller::PyStepResult>()?;
    m.add_class::<controller::PyBarrierRow>()?;
    m.add_class::<simulate::PyDisturbance>()?;
    m.add_class::<simulate::PyRecord>()?;
    m.add_function(wrap_pyfunction!(simulate::py_simulate, m)?)?;
    m.add_function(wrap_pyfunction!(campaign::py_campaign, m)?)?;
    m.add(
        "DEFAULT_SAMPLE_TIME",
        drcbf::decide::controller::DEFAULT_SAMPLE_TIME,
    )?;
    m.add(
        "DEFAULT_CASCADE_POLE",
        drcbf::decide::controller::DEFAULT_CASCADE_POLE,
    )?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
