//! What the robot can see, and what it learns late.
//!
//! Symbols: `foothold` the current stance foothold [m], `look_ahead`,
//! `look_behind` [m], `step` the MPC step index (0 = the first plan) [–].
//!
//! * [`PerceptionWindow`]: the points with
//!   `foothold − look_behind ≤ s ≤ foothold + look_ahead` (both ends
//!   included). [`PerceptionWindow::visible`] borrows them (no copy);
//!   [`PerceptionWindow::view`] builds a map from them alone, so the planner
//!   knows nothing beyond the window (constant extension at its edges).
//! * [`MapUpdate`]: a cost feature that becomes known at MPC step `step`
//!   (an obstacle noticed late). [`TerrainTimeline`] holds the base map and
//!   the map after each update; [`TerrainTimeline::at_step`] is the map the
//!   MPC loop must use at a step (every update with `update.step ≤ step`
//!   applied, in file order for equal steps).

use super::TerrainError;
use super::generate::{MapUpdate, TerrainSpec};
use super::map::TerrainMap;
use serde::Deserialize;
use std::path::Path;

/// A view of the map limited to a look-ahead from the current foothold.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionWindow {
    /// Distance seen ahead of the current foothold [m]. Default 6.0
    /// (ten nominal steps of ≈ 0.535 m, plus a fit half-width).
    pub look_ahead: f64,
    /// Distance seen behind the current foothold [m]. Default 0.0.
    pub look_behind: f64,
}

impl Default for PerceptionWindow {
    fn default() -> Self {
        PerceptionWindow {
            look_ahead: 6.0,
            look_behind: 0.0,
        }
    }
}

/// The points of a window, borrowed from the map.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Visible<'a> {
    /// Positions [m], increasing.
    pub s: &'a [f64],
    /// Costs matching `s`.
    pub cost: &'a [f64],
}

impl PerceptionWindow {
    /// A window with the given look-ahead and no look-behind.
    pub fn new(look_ahead: f64) -> Result<Self, TerrainError> {
        let w = PerceptionWindow {
            look_ahead,
            look_behind: 0.0,
        };
        w.validate()?;
        Ok(w)
    }

    /// Both distances finite and `≥ 0`.
    pub fn validate(&self) -> Result<(), TerrainError> {
        for (field, v) in [
            ("look_ahead", self.look_ahead),
            ("look_behind", self.look_behind),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(TerrainError::param(
                    field,
                    v,
                    "must be a finite number >= 0",
                ));
            }
        }
        Ok(())
    }

    /// `[foothold − look_behind, foothold + look_ahead]` [m].
    pub fn bounds(&self, foothold: f64) -> (f64, f64) {
        (foothold - self.look_behind, foothold + self.look_ahead)
    }

    /// The visible points, borrowed; `O(log n)`, no allocation.
    pub fn visible<'a>(&self, map: &'a TerrainMap, foothold: f64) -> Visible<'a> {
        let (lo, hi) = self.bounds(foothold);
        let (s, cost) = map.points_in(lo, hi);
        Visible { s, cost }
    }

    /// A map built from the visible points only. Errors if the settings are
    /// invalid, `foothold` is not finite, or no point is visible
    /// ([`TerrainError::Empty`]).
    pub fn view(&self, map: &TerrainMap, foothold: f64) -> Result<TerrainMap, TerrainError> {
        self.validate()?;
        if !foothold.is_finite() {
            return Err(TerrainError::param(
                "foothold",
                foothold,
                "must be a finite number",
            ));
        }
        let (lo, hi) = self.bounds(foothold);
        map.restrict(lo, hi)
    }
}

/// The base map and the map after each timed update.
#[derive(Clone, Debug)]
pub struct TerrainTimeline {
    base: TerrainMap,
    /// `(step, map with every update up to and including this step)`,
    /// increasing in `step`.
    stages: Vec<(usize, TerrainMap)>,
}

impl TerrainTimeline {
    /// Apply `updates` (any order; equal steps in the given order) to `base`.
    /// Relative paths in features resolve against `base_dir`.
    pub fn new(
        base: TerrainMap,
        updates: &[MapUpdate],
        base_dir: &Path,
    ) -> Result<TerrainTimeline, TerrainError> {
        let mut order: Vec<usize> = (0..updates.len()).collect();
        order.sort_by_key(|&k| (updates[k].step, k));
        let extent = base.range();
        let mut stages: Vec<(usize, TerrainMap)> = Vec::new();
        let mut current = base.clone();
        for k in order {
            let u = &updates[k];
            let at = format!("updates[{k}].feature.");
            let field = u.feature.compile(&at, base_dir, extent)?;
            // Sampled at the map's points, so it must be wider than their spacing.
            u.feature
                .check_resolved(&at, base.s(), "the map's spacing")?;
            current = current.with_added(&field, &format!("updates[{k}]"))?;
            match stages.last_mut() {
                Some((step, map)) if *step == u.step => *map = current.clone(),
                _ => stages.push((u.step, current.clone())),
            }
        }
        Ok(TerrainTimeline { base, stages })
    }

    /// The map before any update.
    pub fn base(&self) -> &TerrainMap {
        &self.base
    }

    /// The steps at which the map changes, increasing.
    pub fn update_steps(&self) -> impl Iterator<Item = usize> + '_ {
        self.stages.iter().map(|(s, _)| *s)
    }

    /// The map known at MPC step `step`; `O(log u)`, no allocation.
    pub fn at_step(&self, step: usize) -> &TerrainMap {
        let j = self.stages.partition_point(|(s, _)| *s <= step);
        if j == 0 {
            &self.base
        } else {
            &self.stages[j - 1].1
        }
    }
}

impl TerrainSpec {
    /// Base map plus the timed updates, ready for the MPC loop.
    pub fn timeline(&self, base_dir: &Path) -> Result<TerrainTimeline, TerrainError> {
        TerrainTimeline::new(self.build(base_dir)?, &self.updates, base_dir)
    }
}
