//! `stepwise._native`: the compiled half of the Python package `stepwise`
//! (re-exported by `python/stepwise/__init__.py`; import `stepwise`, not
//! this module).
//!
//! Arrays cross as numpy float64: section state `x = [θst⁻, θ̇st⁻, θ̇sw⁻]`
//! (3,) [rad, rad/s, rad/s], optionally with the stance toe `p` [m] as a
//! fourth entry; full state `q = [θst, θsw, θ̇st, θ̇sw]` (4,); controls
//! `u = [ι1, ι2, kp1, kp2, kd1, kd2]` (6,) [N·s, N·s, N·m/rad, N·m/rad,
//! N·m·s/rad, N·m·s/rad]. Settings cross as TOML text (or a dict turned
//! into TOML) through the library's own serde path. Long calls (building a
//! walker or a scenario, `walk`, `plan`, `sweep`) release the GIL.

mod errors;
mod online;
mod scenario;
mod sweep;
mod walker;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("StepwiseError", m.py().get_type::<errors::StepwiseError>())?;
    m.add_class::<walker::CompassGait>()?;
    m.add_class::<walker::PassiveGait>()?;
    m.add_class::<walker::StepResult>()?;
    m.add_class::<scenario::Scenario>()?;
    m.add_class::<online::Controller>()?;
    m.add_class::<scenario::WalkResult>()?;
    m.add_class::<scenario::PlanResult>()?;
    m.add_function(wrap_pyfunction!(scenario::walk, m)?)?;
    m.add_function(wrap_pyfunction!(scenario::plan, m)?)?;
    m.add_class::<sweep::Sweep>()?;
    m.add_class::<sweep::SweepResult>()?;
    m.add_function(wrap_pyfunction!(sweep::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(walker::time_rust_step, m)?)?;
    Ok(())
}
