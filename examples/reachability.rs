//! The step lengths the walker can reach within its control bounds, measured
//! on the planner's model (module `foothold_search`, `Reachability`):
//! `cargo run --release --example reachability [-- scenario.toml]`
//! (default: the embedded default scenario).
use std::path::Path;
use stepwise::foothold_search::Reachability;
use stepwise::planner::WalkerDynamics;
use stepwise::scenario::Scenario;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let scenario = match std::env::args().nth(1) {
        Some(path) => Scenario::load(Path::new(&path))?,
        None => Scenario::default_scenario()?,
    };
    let setup = &scenario.setup;
    let s = &setup.settings;
    let dynamics = WalkerDynamics::new(&setup.walker, &s.planner)?;
    let start = std::time::Instant::now();
    let r = Reachability::measure(&dynamics, &setup.walker.gait().section, &s.cost, s.solver)?;
    let time = start.elapsed().as_secs_f64();
    println!(
        "scenario {}: passive step L* = {:.6} m",
        scenario.file, r.passive
    );
    println!("target [m]  target/L*  one step [m]  sustained (3 steps) [m]");
    for (t, one, sus) in &r.table {
        println!("{t:10.4}  {:9.2}  {one:12.4}  {sus:23.4}", t / r.passive);
    }
    println!(
        "one step: {:.4} .. {:.4} m; sustained: {:.4} .. {:.4} m ({:.3} s to measure)",
        r.one_step.0, r.one_step.1, r.sustained.0, r.sustained.1, time
    );
    let start = std::time::Instant::now();
    let q =
        Reachability::measure_one_step(&dynamics, &setup.walker.gait().section, &s.cost, s.solver)?;
    println!(
        "quick scan (what the planner uses): one step {:.4} .. {:.4} m ({:.3} s)",
        q.one_step.0,
        q.one_step.1,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}
