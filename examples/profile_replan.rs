//! Runs the unified controller's replans of a walk many times, for profilers
//! (the bench `mpc replans in a walk`, without criterion):
//! `cargo run --release --example profile_replan -- SCENARIO.toml|default [FROM] [COUNT] [REPEAT]`.
//!
//! Walks the scenario to touchdown `FROM + COUNT` (default 15, 10), keeping a copy of the
//! controller before each replan at touchdowns `FROM..FROM + COUNT`, then runs those `COUNT`
//! replans `REPEAT` times (default 1) from their copies. With `REPEAT = 0` only the walk runs,
//! so two runs under `valgrind --tool=callgrind` differenced give the instructions of the
//! replans alone. Prints a checksum of the decided controls.

use stepwise::cost::FootholdCost;
use stepwise::error::Error;
use stepwise::models::compass_gait::Section;
use stepwise::mpc::{Controller, Decision, Ground as _, TerrainGround, Unified, walk_with};
use stepwise::scenario::Scenario;

/// The unified controller, copied before each replan at touchdowns `from..to`.
struct Captured {
    inner: Unified,
    n: usize,
    from: usize,
    to: usize,
    saved: Vec<(Unified, usize, Section, f64)>,
}

impl Controller for Captured {
    fn name(&self) -> &'static str {
        "unified"
    }
    fn decide(&mut self, x: &Section, view: &dyn FootholdCost) -> Result<Decision, Error> {
        if (self.from..self.to).contains(&self.n) {
            let centre = self.inner.next_foothold(x).unwrap_or(x[3]);
            self.saved.push((self.inner.clone(), self.n, *x, centre));
        }
        self.n += 1;
        self.inner.decide(x, view)
    }
    fn next_foothold(&self, x: &Section) -> Option<f64> {
        self.inner.next_foothold(x)
    }
    fn reference(&self) -> Option<(u64, &stepwise::reference::Reference<4>)> {
        Controller::reference(&self.inner)
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("default");
    let arg =
        |i: usize, default: usize| args.get(i).and_then(|s| s.parse().ok()).unwrap_or(default);
    let (from, count, repeat) = (arg(2, 15), arg(3, 10), arg(4, 1));
    let mut sc = if which == "default" {
        let mut sc = Scenario::default_scenario().expect("default scenario");
        sc.setup.disturbances = Default::default();
        sc
    } else {
        Scenario::load(std::path::Path::new(which)).expect("scenario")
    };
    sc.setup.settings.steps = from + count;
    let mut captured = Captured {
        inner: Unified::new(&sc.setup.walker, &sc.setup.settings).expect("controller"),
        n: 0,
        from,
        to: from + count,
        saved: Vec::new(),
    };
    let walked = walk_with(&sc.setup, &sc.ground, &mut captured, &mut |_| {}).expect("walk");
    assert_eq!(walked.steps.len(), from + count, "the walk fell");
    let mut acc = 0.0;
    for _ in 0..repeat {
        let mut saved = captured.saved.clone();
        acc += replay(&mut saved, &sc.ground);
    }
    println!("{acc:.17e}");
}

/// The saved replans, once (its own function: `valgrind --tool=callgrind
/// --toggle-collect='*replay*'` counts it alone).
#[inline(never)]
fn replay(saved: &mut [(Unified, usize, Section, f64)], ground: &TerrainGround) -> f64 {
    let mut acc = 0.0;
    for (controller, n, x, centre) in saved.iter_mut() {
        let view = ground.view(*n, *centre);
        let u = controller.decide(x, &view).expect("decide").u;
        acc += u.iter().sum::<f64>();
    }
    acc
}
