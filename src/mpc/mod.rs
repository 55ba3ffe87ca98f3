//! Model-predictive control over footsteps (paper §III-C, last paragraph):
//! at every touchdown measure the state, warm-start from the shifted plan,
//! replan `N` steps with iLQR, apply `u₀ + K₀ (x − x₀*)` clamped to the
//! bounds, simulate one step of the plant (which may differ from the model
//! and be disturbed), repeat.
//!
//! Symbols and units:
//! - `x = [θst⁻, θ̇st⁻, θ̇sw⁻, p]` section state just before a touchdown
//!   [rad, rad/s, rad/s, m]; `x_ref` the passive gait's section state;
//!   `q = [θst, θsw, θ̇st, θ̇sw]` the full state.
//! - `u = [ι1, ι2, kp1, kp2, kd1, kd2]` [N·s, N·s, N·m/rad, N·m/rad,
//!   N·m·s/rad, N·m·s/rad]; `k_fb` (`K₀`) the first feedback gain of the plan.
//! - step `n` is the swing from touchdown `n` (state `x_n`) to touchdown
//!   `n + 1`; its stance toe, the **foothold of step n**, is
//!   `x_{n+1}[3] = x_n[3] + step_length(q⁻(x_n))` [m] along the ramp.
//! - `t` time since the start of the walk [s]; a push acts at `time` [s]
//!   after the impact that starts its step.
//!
//! What the plant may do to the walker ([`Disturbances`]): a hip push
//! ([`Push`], impulse [N·s]), a stance-toe slip ([`Slip`], [m]), sensor noise
//! ([`SensorNoise`], seeded ChaCha8, Gaussian by Box–Muller) and terrain the
//! planner learns late (a [`Ground`] whose [`Ground::view`] depends on the
//! step). Parameter mismatch: the [`Plant`] has its own parameters and the
//! planner's PD reference.
//!
//! ## Modules, in the order data flows
//!
//! | module | what it owns |
//! |---|---|
//! | [`settings`] | [`MpcSettings`], [`ReactionSettings`], [`PlanFrom`]: every setting of the loop and its controllers, validated once |
//! | [`disturbance`] | pushes, slips, sensor noise and the seeded [`Sensors`] |
//! | [`plant`] | the simulated robot, sole owner of the true parameters |
//! | [`ground`] | the true terrain cost and the view a controller gets at each step |
//! | [`controller`] | the [`Controller`] interface and the records of what a controller did |
//! | [`footholds_first`] | the hierarchical baseline (discrete foothold search, then a fixed tracker) |
//! | [`baselines`] | the strong baselines: footholds-first with the iLQR tracker, the one-step-horizon unified controller |
//! | [`reaction`] | the in-step push reaction and the recovery guesses |
//! | [`robust`] | the safety filter: the committed step tried on the models the estimate still allows |
//! | [`unified`] | the paper's controller |
//! | [`run`] | the walk loop |
//! | [`log`] | the record of a walk and its summary |
//! | [`open_loop`] | one open-loop plan with every iteration (the paper's Fig. 7–8) |
//!
//! Dependencies point down this table's order, never up: the controllers
//! see only measurements and terrain views, the loop sees controllers
//! through [`Controller`], and the report reads the [`log`].
//!
//! A fall of the plant ends the walk and is reported in [`Walk::outcome`];
//! it is never an error.
//!
//! Allocation: the iLQR solver is set up once per walk and a replan does not
//! allocate (`tests/no_alloc.rs`, `tests/mpc.rs`). The loop itself allocates
//! outside the replan: the step log, trajectory samples, the recorded plan
//! and iteration history (one `Vec` each per step), the integrator records
//! of a plant step (a buffer reused across steps), and whatever
//! [`Ground::view`] builds (the terrain adapter builds the windowed map of
//! the step).

pub mod baselines;
pub mod controller;
pub mod disturbance;
pub mod footholds_first;
pub mod ground;
pub mod log;
pub mod online;
pub mod open_loop;
pub mod plant;
pub mod reaction;
pub mod robust;
pub mod run;
pub mod settings;
mod survive;
pub mod unified;

pub use controller::{Controller, Decision, Passive, Reaction, RecoveryGuess, Replan, Score};
pub use disturbance::{Disturbances, Push, SensorNoise, Sensors, Slip};
pub use footholds_first::{FootholdsFirst, FootholdsFirstSettings};
pub use ground::{Ground, Static, TerrainGround, TerrainView};
pub use log::{Event, EventKind, Sample, StepLog, Walk, WalkOutcome, WalkSummary, deviation};
pub use online::Online;
pub use open_loop::{OpenLoopPlan, open_loop_plan};
pub use plant::{Plant, PlantStep};
pub use reaction::{GAIN_PRESETS, recovery_candidates};
pub use robust::{Robust, RobustSettings, SafetyCheck};
pub use run::{ControllerKind, WalkSetup, start_state, walk, walk_with};
pub use settings::{
    MAX_DETECTION_DELAY, MAX_EVALUATIONS, MAX_SEARCH_BUDGET, MAX_SEARCH_RESTARTS, MAX_STEPS,
    MpcSettings, PlanFrom, ReactionSettings,
};
pub use unified::Unified;
