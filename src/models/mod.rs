//! Walking models.
pub mod compass_gait;
