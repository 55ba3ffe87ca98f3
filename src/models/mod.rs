//! Walking models.
pub mod compass_gait;
pub mod slip;
