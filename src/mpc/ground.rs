//! The ground and what a controller may see of it: the true foothold cost
//! (the plant's), and at each step the view the planner gets — the map
//! with the late updates known by then, restricted to the perception
//! window around the measured stance foothold.
//!
//! Symbols: `s`, `p` positions along the ramp [m]; `c(s)` terrain cost [–].

use crate::cost::FootholdCost;
use crate::error::Error;
use crate::terrain::{
    LocalModelSettings, LocalQuadratic, PerceptionWindow, TerrainMap, TerrainTimeline,
};

/// What the walker stands on: the true cost of a foothold, and what the
/// planner knows of it at each step.
pub trait Ground {
    /// The planner's view at one step (a foothold cost with local models).
    type View<'a>: FootholdCost
    where
        Self: 'a;
    /// True cost `c(s)` of a foothold at `s` [m] (every late update included:
    /// the obstacle is there, the planner just has not seen it).
    fn cost(&self, s: f64) -> f64;
    /// What the planner knows at MPC step `step` with its stance foot at
    /// `foothold` [m] (perception window, updates known so far).
    fn view(&self, step: usize, foothold: f64) -> Self::View<'_>;
    /// Steps at which the planner learns something new, with a label (for
    /// the report's "obstacle" markers). Default none.
    fn reveals(&self) -> Vec<(usize, String)> {
        Vec::new()
    }
}

/// A ground known completely from the start, given by one foothold cost.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Static<F>(pub F);

impl<F: FootholdCost> Ground for Static<F> {
    type View<'a>
        = &'a F
    where
        F: 'a;
    fn cost(&self, s: f64) -> f64 {
        self.0.cost(s)
    }
    fn view(&self, _step: usize, _foothold: f64) -> &F {
        &self.0
    }
}

/// A terrain cost map as the walker's ground: the true map has every timed
/// update applied; the planner sees at step `n` the map with the updates
/// known by then ([`TerrainTimeline::at_step`]), restricted to its
/// perception window around the stance foothold when one is set
/// ([`PerceptionWindow::view`]: constant extension beyond the window).
#[derive(Clone, Debug)]
pub struct TerrainGround {
    timeline: TerrainTimeline,
    window: Option<PerceptionWindow>,
    local: LocalModelSettings,
    reveals: Vec<(usize, String)>,
}

impl TerrainGround {
    /// `reveals` labels the steps at which updates become known (for the report).
    pub fn new(
        timeline: TerrainTimeline,
        window: Option<PerceptionWindow>,
        local: LocalModelSettings,
    ) -> Result<TerrainGround, Error> {
        local.validate()?;
        if let Some(w) = &window {
            w.validate()?;
        }
        let reveals = timeline
            .update_steps()
            .map(|k| (k, format!("terrain update known at step {k}")))
            .collect();
        Ok(TerrainGround {
            timeline,
            window,
            local,
            reveals,
        })
    }

    /// The local-model settings the planner's view uses.
    pub fn local_settings(&self) -> &LocalModelSettings {
        &self.local
    }

    /// The true map (every update applied).
    pub fn truth(&self) -> &TerrainMap {
        self.timeline.at_step(usize::MAX)
    }

    /// The perception window, if one is set.
    pub fn window(&self) -> Option<&PerceptionWindow> {
        self.window.as_ref()
    }

    /// Where the updates that become known at `step` change the cost most
    /// (the position of the obstacle, for the report) [m]; `None` when no
    /// update is known at `step` or it changes nothing.
    pub fn update_position(&self, step: usize) -> Option<f64> {
        let after = self.timeline.at_step(step);
        let before = match step.checked_sub(1) {
            Some(k) => self.timeline.at_step(k),
            None => self.timeline.base(),
        };
        let (mut best, mut at) = (0.0, None);
        for (&s, &c) in after.s().iter().zip(after.costs()) {
            let d = (c - before.cost(s)).abs();
            if d > best {
                (best, at) = (d, Some(s));
            }
        }
        at
    }
}

/// The planner's view of a [`TerrainGround`] at one step.
#[derive(Clone, Debug)]
pub enum TerrainView<'a> {
    /// The whole map known at this step.
    Full(&'a TerrainMap, LocalModelSettings),
    /// The map restricted to the perception window.
    Window(TerrainMap, LocalModelSettings),
    /// Nothing visible: zero cost.
    Blind,
}

impl TerrainView<'_> {
    fn parts(&self) -> Option<(&TerrainMap, &LocalModelSettings)> {
        match self {
            TerrainView::Full(m, s) => Some((m, s)),
            TerrainView::Window(m, s) => Some((m, s)),
            TerrainView::Blind => None,
        }
    }
}

impl FootholdCost for TerrainView<'_> {
    fn cost(&self, p: f64) -> f64 {
        self.parts().map_or(0.0, |(m, _)| m.cost(p))
    }
    /// The terrain module's local model with its value replaced by the true
    /// `c(p0)` (the cost contract: `local(p0).value == cost(p0)`; eq. 14's
    /// value is the fit's). A failed fit falls back to the interpolant's
    /// expansion with the curvature floored at `min_curvature`.
    fn local(&self, p0: f64) -> LocalQuadratic {
        let Some((m, s)) = self.parts() else {
            return LocalQuadratic {
                p0,
                value: 0.0,
                slope: 0.0,
                curvature: 0.0,
            };
        };
        let value = m.cost(p0);
        match m.local_model(p0, s) {
            Ok(q) => LocalQuadratic { value, ..q },
            Err(_) => {
                let (c, c1, c2) = m.derivatives(p0);
                LocalQuadratic {
                    p0,
                    value: c,
                    slope: c1,
                    curvature: c2.max(s.min_curvature),
                }
            }
        }
    }
    /// The map's expectation under the spread, over the view's points, its curvature floored at
    /// `min_curvature` as the default local model's is (so a spread changes the slope the
    /// planner sees, not how far it lets a foothold move in one iteration).
    fn smoothed(&self, p0: f64, sigma: f64) -> LocalQuadratic {
        let Some((m, s)) = self.parts() else {
            return self.local(p0);
        };
        let (value, slope, curvature) = m.smoothed(p0, sigma);
        LocalQuadratic {
            p0,
            value,
            slope,
            curvature: curvature.max(s.min_curvature),
        }
    }
}

impl Ground for TerrainGround {
    type View<'a> = TerrainView<'a>;
    fn cost(&self, s: f64) -> f64 {
        self.truth().cost(s)
    }
    fn view(&self, step: usize, foothold: f64) -> TerrainView<'_> {
        let map = self.timeline.at_step(step);
        match &self.window {
            None => TerrainView::Full(map, self.local),
            Some(w) => match w.view(map, foothold) {
                Ok(m) => TerrainView::Window(m, self.local),
                Err(_) => TerrainView::Blind,
            },
        }
    }
    fn reveals(&self) -> Vec<(usize, String)> {
        self.reveals.clone()
    }
}
