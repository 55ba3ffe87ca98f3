//! Shared helpers: the committed independent reference (scipy, see
//! `tools/reference/README.md`) and walkers.
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use stepwise::gait::Walker;
use stepwise::integrate::Settings;
use stepwise::models::compass_gait::{ControlBounds, Params};

pub fn reference() -> Value {
    serde_json::from_str(stepwise::paper::REFERENCE_JSON).expect("reference JSON")
}

pub fn vector<const N: usize>(v: &Value) -> SVector<f64, N> {
    let a = v.as_array().expect("array");
    assert_eq!(a.len(), N);
    SVector::from_fn(|i, _| a[i].as_f64().expect("number"))
}

pub fn matrix<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    let rows = v.as_array().expect("rows");
    SMatrix::from_fn(|i, j| rows[i][j].as_f64().expect("number"))
}

pub fn walker(slope: f64, settings: Settings) -> Walker {
    Walker::new(
        Params {
            slope,
            ..Params::default()
        },
        ControlBounds::default(),
        settings,
    )
    .expect("walker")
}

/// A step recorded in the default walk that grazes the ground at mid-stance:
/// the planner's fast integrator steps over the brief dip of the witness,
/// the accurate plant strikes there (section state, controls).
pub fn grazing_step() -> (SVector<f64, 4>, SVector<f64, 6>) {
    let x = SVector::<f64, 4>::from([
        0.26721772260186916,
        1.264180034061102,
        0.9239238508353401,
        1.6185262301413366,
    ]);
    let u = SVector::<f64, 6>::from([
        0.003426372147853033,
        0.06896404418296108,
        0.7272331451615885,
        0.09643829131473744,
        1.2216236663123896,
        5.7414294675039335,
    ]);
    (x, u)
}

/// A walk with every wall time zeroed (the only non-deterministic fields).
pub fn without_times(mut w: stepwise::mpc::Walk) -> stepwise::mpc::Walk {
    for s in &mut w.steps {
        if let Some(r) = &mut s.replan {
            r.time_s = 0.0;
            for h in &mut r.history {
                h.time_s = 0.0;
            }
        }
        if let Some(r) = &mut s.reaction {
            r.time_s = 0.0;
        }
    }
    w
}

/// Run the `stepwise` binary: exit code, stdout, stderr.
pub fn stepwise(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_stepwise"))
        .args(args)
        .output()
        .expect("run stepwise");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}
