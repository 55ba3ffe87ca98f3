use nalgebra::SVector;
use stepwise::ilqr::Dynamics;
use stepwise::planner::WalkerDynamics;
use stepwise::scenario::Scenario;
use std::time::Instant;
fn main() {
    let sc = Scenario::default_scenario().unwrap();
    let s = &sc.setup.settings;
    let d = WalkerDynamics::new(&sc.setup.walker, &s.planner).unwrap();
    let x = sc.setup.x0;
    let u = SVector::<f64, 6>::from([0.1, 0.2, 1.0, -1.0, 0.2, 0.1]);
    let n = 2000;
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(d.step(&x, &u)); } let a = t.elapsed().as_secs_f64() / n as f64;
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(d.step_with_cost(&x, &u)); } let b = t.elapsed().as_secs_f64() / n as f64;
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(d.linearize(&x, &u)); } let c = t.elapsed().as_secs_f64() / n as f64;
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(d.linearize_with_cost(&x, &u)); } let e = t.elapsed().as_secs_f64() / n as f64;
    let t = Instant::now(); for _ in 0..n { std::hint::black_box(sc.setup.walker.return_map().step::<4,4,6>(&x, &u)); } let f = t.elapsed().as_secs_f64() / n as f64;
    println!("plain return map {:.1} us, planner step {:.1} us, step_with_cost {:.1} us, linearize {:.1} us, linearize_with_cost {:.1} us", f*1e6, a * 1e6, b * 1e6, c * 1e6, e * 1e6);
}
