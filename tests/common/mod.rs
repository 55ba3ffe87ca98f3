//! Shared helpers: the committed independent reference (scipy, see
//! `tools/reference/README.md`) and walkers.
#![allow(dead_code)]

use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use stepwise::gait::Walker;
use stepwise::integrate::Settings;
use stepwise::models::compass_gait::{ControlBounds, Params};

pub fn reference() -> Value {
    serde_json::from_str(include_str!("../data/compass_gait_reference.json")).expect("reference JSON")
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
    Walker::new(Params { slope, ..Params::default() }, ControlBounds::default(), settings).expect("walker")
}
