//! Runs one kind of work many times, for profilers:
//! `cargo run --release --example profile_step -- step|analytic|dual|forward|central [N] [fast]`
//! (`fast`: the planner's integrator preset instead of the accurate one).
use stepwise::gait::Walker;
use stepwise::integrate::Settings;
use stepwise::linearize::Linearizer;
use stepwise::models::compass_gait::{Controls, Section};

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let what = args.get(1).map(String::as_str).unwrap_or("step");
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let settings = match args.get(3).map(String::as_str) {
        Some("fast") => Settings::fast(),
        _ => Settings::accurate(),
    };
    let walker = Walker::default_walker()
        .and_then(|w| w.with_settings(settings))
        .expect("default walker");
    let x = walker.gait().section + Section::new(0.01, -0.03, 0.05, 0.0);
    let u = Controls::from([0.3, 0.2, 8.0, -4.0, 1.5, 0.5]);
    let mut acc = 0.0;
    for _ in 0..n {
        acc += match Linearizer::from_name(what) {
            Some(method) => walker
                .linearize(method, &x, &u)
                .ok()
                .and_then(|(_, j)| j)
                .map_or(0.0, |j| j.a[(0, 0)]),
            None => walker
                .step(&x, &u)
                .ok()
                .and_then(|o| o.impact().map(|s| s.time))
                .unwrap_or(0.0),
        };
    }
    println!("{acc}");
}
