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

pub mod cost;
pub mod error;
pub mod gait;
pub mod hybrid;
pub mod ilqr;
pub mod integrate;
pub mod linearize;
pub mod models;
pub mod mpc;
pub mod planner;
pub mod output;
pub mod reference;
pub mod report;
pub mod return_map;
pub mod scenario;
pub mod baseline;
pub mod simulate;
pub mod terrain;

pub use error::Error;
