//! Table I for the SLIP runner, the accuracy half: over every case of the
//! independent scipy reference (`data/slip_reference.json`), the largest
//! error of the apex map and of each lineariser's Jacobians at the
//! accurate and the fast integrator setting. The time half is
//! `cargo bench --bench slip`. Run: `cargo run --release --example slip_table1`.

use nalgebra::{SMatrix, SVector};
use serde_json::Value;
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::models::slip::{Params, Slip};
use stepwise::return_map::ReturnMap;

fn vector<const N: usize>(v: &Value) -> SVector<f64, N> {
    SVector::from_fn(|i, _| v[i].as_f64().expect("number"))
}

fn matrix<const R: usize, const C: usize>(v: &Value) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|i, j| v[i][j].as_f64().expect("number"))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let reference: Value = serde_json::from_str(include_str!("../data/slip_reference.json"))?;
    let cases = reference["cases"].as_array().ok_or("no cases")?;
    let slip = Slip::new(Params::default())?;
    println!(
        "{} reference cases; largest |error| over all of them",
        cases.len()
    );
    for (label, settings) in [
        ("accurate", Settings::accurate()),
        ("fast", Settings::fast()),
    ] {
        let map = ReturnMap::new(&slip, settings);
        let mut apex: f64 = 0.0;
        let mut jac = [0.0f64; 4];
        for case in cases {
            let (x, u) = (vector::<4>(&case["x"]), vector::<2>(&case["u"]));
            let step = *map.step(&x, &u).impact().ok_or("a reference case fell")?;
            apex = apex.max((step.x_next - vector::<4>(&case["x_next"])).amax());
            let (a, b) = (matrix::<4, 4>(&case["A"]), matrix::<4, 2>(&case["B"]));
            for (k, m) in Linearizer::ALL.into_iter().enumerate() {
                let j = map
                    .linearize::<6, 4, 2, 6>(m, &x, &u)?
                    .1
                    .ok_or("no Jacobian")?;
                jac[k] = jac[k].max((j.a - a).amax().max((j.b - b).amax()));
            }
        }
        println!("{label:>8}: apex map {apex:.1e}");
        for (k, m) in Linearizer::ALL.into_iter().enumerate() {
            println!("{label:>8}: {:<8} Jacobians {:.1e}", m.name(), jac[k]);
        }
    }
    Ok(())
}
