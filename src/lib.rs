//! # stepwise
//!
//! Footstep-by-footstep planning and control of legged robots: foothold
//! selection, motion planning and feedback design solved as one iLQR problem
//! over the step-to-step (Poincaré) return map of a hybrid walking model.
//!
//! The discrete problem (paper eq. 15):
//!
//! ```text
//! min_u  Φ(x_N) + Σ_n L_n(x_n, u_n)      s.t.  x_{n+1} = P(x_n, u_n),  x_0 = x_init
//! ```
//!
//! where `P` is one whole step of the walker: lift the section state to the
//! full state (`D⁻¹`), apply the impact with the toe impulses (`M`), integrate
//! the controlled swing until the next heel strike (`f`, `φ`), project (`D`).
//!
//! See `ARCHITECTURE.md` for the data flow and `docs/model.md` for the
//! derivation of the model and of the linearisation.
//!
//! ```
//! use stepwise::gait::Walker;
//! use stepwise::linearize::Linearizer;
//! use stepwise::models::compass_gait::Controls;
//!
//! // Drake's compass gait on a 3° slope, tracking its own passive gait.
//! let walker = Walker::default_walker()?;
//! let gait = walker.gait();
//! assert!((gait.period - 0.7343).abs() < 1e-3);
//! assert!(gait.eigenvalues.iter().all(|l| l.norm() < 1.0)); // stable
//!
//! // One step from the fixed point with a small push-off, and its Jacobians.
//! let u = Controls::from([0.0, 0.2, 0.0, 0.0, 0.0, 0.0]);
//! let (outcome, jacobians) = walker.linearize(Linearizer::Analytic, &gait.section, &u)?;
//! let step = outcome.impact().expect("a regular touchdown");
//! let b = jacobians.expect("Jacobians of a regular step").b;
//! assert!(step.time > 0.0 && b[(1, 1)] != 0.0); // push-off changes the next stance rate
//! # Ok::<(), stepwise::Error>(())
//! ```

// Units are written in brackets in the docs ([m], [s], [N·s]); rustdoc
// would take them for links.
#![allow(rustdoc::broken_intra_doc_links)]

pub mod cost;
pub mod error;
pub mod estimate;
pub mod foothold_search;
pub mod gait;
pub mod hybrid;
pub mod ilqr;
pub mod input;
pub mod integrate;
pub mod linearize;
pub mod model_dynamics;
pub mod model_mpc;
pub mod models;
pub mod mpc;
pub mod numbers;
pub mod output;
pub mod overrides;
pub mod paper;
pub mod planner;
pub mod plot;
pub mod reference;
pub mod report;
pub mod return_map;
pub mod scenario;
pub mod sensitivity;
pub mod simulate;
pub mod sweep;
pub mod terrain;
pub mod viability;

pub use error::Error;
