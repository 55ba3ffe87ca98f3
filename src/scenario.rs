//! Scenarios (TOML).
