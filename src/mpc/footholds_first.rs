//! Baselines for `stepwise walk --compare`: the hierarchical "footholds
//! first, then motion, then control" pipeline the paper argues against
//! ([`FootholdsFirst`]), and the passive walker (`u = 0`, in
//! [`super::Passive`]).
//!
//! ## Footholds first (a fair representative of the hierarchical pipeline)
//!
//! Replanned at every touchdown, with the same perception (the same
//! [`super::Ground::view`]) and the same horizon `N` as the unified
//! controller:
//!
//! 1. **Foothold search** (discrete, dynamics-blind): choose the next `N`
//!    step lengths `L_1 … L_N` from a grid
//!    `[step_min_fraction, step_max_fraction] × L*` (`L*` the passive step
//!    length [m], spacing `step_spacing` [m]) by dynamic programming over
//!    (foothold position on the grid, last step length), minimising
//!    `Σ_k w_terrain c(f_k) + w_nominal (L_k − L*)² + w_change (L_k − L_{k−1})²`
//!    with `f_k = f_{k−1} + L_k` and `L_0` the step being taken. The two
//!    quadratic terms stand in for "what the robot can do": stay near its
//!    natural stride and change it gradually.
//! 2. **Tracking** (a fixed controller): the next touchdown's stance angle
//!    sets the next step length, `L = 2 l sin(θst⁻ − γ)`, so the target is
//!    `θst* = γ + asin(L_1 / 2l)` with the passive gait's rates. One step of
//!    the linearisation at the passive gait, `δx⁺ = A δx + B u`, gives the
//!    constrained one-step LQR (deadbeat when feasible)
//!    `min_u ½ ‖W (A δx + B u − δx*)‖² + ½ uᵀ R u`, `u` in the bounds, solved
//!    by the same box QP as the planner. `A`, `B`, `W`, `R` are computed once:
//!    the controller's gains never change. At the passive gait the PD gains
//!    have no first-order effect (`∂P/∂k = 0` on the reference), so the
//!    tracker acts through the two toe impulses.
//!
//! Symbols: `f_k` footholds [m], `L_k` step lengths [m], `c` terrain cost,
//! `W = diag(q_theta, q_rate, q_rate, 0)`, `R` the unified cost's effort
//! weights.

use super::controller::{Controller, Decision};
use super::settings::MpcSettings;
use crate::cost::FootholdCost;
use crate::error::Error;
use crate::gait::Walker;
use crate::hybrid::HybridModel;
use crate::ilqr::{BoxQpSettings, clamp, solve_box_qp};
use crate::linearize::Linearizer;
use crate::models::compass_gait::{CompassGait, Controls, Section};
use nalgebra::{SMatrix, SVector};

/// Settings of the footholds-first baseline. Defaults in `Default`.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FootholdsFirstSettings {
    /// Shortest candidate step, as a fraction of the passive step. Default 0.8.
    pub step_min_fraction: f64,
    /// Longest candidate step, as a fraction of the passive step. Default 1.2
    /// (the paper's ±20 % fit region).
    pub step_max_fraction: f64,
    /// Grid spacing of footholds and step lengths [m]. Default 0.01.
    pub step_spacing: f64,
    /// Weight on `(L − L*)²` [1/m²]. Default 10.
    pub w_nominal: f64,
    /// Weight on `(L_k − L_{k−1})²` [1/m²]. Default 50.
    pub w_change: f64,
    /// Tracking weight on the next stance angle [1/rad²]. Default 1000.
    pub q_theta: f64,
    /// Tracking weight on the next rates [s²/rad²]. Default 1.
    pub q_rate: f64,
}

impl Default for FootholdsFirstSettings {
    fn default() -> Self {
        FootholdsFirstSettings {
            step_min_fraction: 0.8,
            step_max_fraction: 1.2,
            step_spacing: 0.01,
            w_nominal: 10.0,
            w_change: 50.0,
            q_theta: 1000.0,
            q_rate: 1.0,
        }
    }
}

impl FootholdsFirstSettings {
    /// Check ranges.
    pub fn validate(&self) -> Result<(), Error> {
        let bad = |field, value: f64, reason| {
            Err(Error::InvalidParameter {
                field,
                value,
                reason,
            })
        };
        if !(self.step_min_fraction > 0.0 && self.step_min_fraction <= 1.0) {
            return bad(
                "step_min_fraction",
                self.step_min_fraction,
                "must be in (0, 1]",
            );
        }
        if !(self.step_max_fraction >= 1.0 && self.step_max_fraction <= 2.0) {
            return bad(
                "step_max_fraction",
                self.step_max_fraction,
                "must be in [1, 2]",
            );
        }
        if !(self.step_spacing >= 1e-3 && self.step_spacing <= 0.1) {
            return bad(
                "step_spacing",
                self.step_spacing,
                "must be in [0.001, 0.1] m",
            );
        }
        for (field, v) in [
            ("w_nominal", self.w_nominal),
            ("w_change", self.w_change),
            ("q_theta", self.q_theta),
            ("q_rate", self.q_rate),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(field, v, "must be finite and >= 0");
            }
        }
        Ok(())
    }
}

/// Most inner updates of one foothold search (~2 s on one core; the default
/// spacing at horizon 100 needs 3.1e8).
pub const MAX_SEARCH_WORK: f64 = 5e8;

impl FootholdsFirstSettings {
    /// Cells of the search's two tables and its inner updates, for the
    /// passive step `step_passive` [m] and `horizon` steps (as in `search`).
    pub fn search_size(&self, step_passive: f64, horizon: usize) -> (f64, f64) {
        let d = self.step_spacing;
        let m_min = (self.step_min_fraction * step_passive / d).round().max(1.0);
        let m_max = (self.step_max_fraction * step_passive / d)
            .round()
            .max(m_min);
        let (n, nl) = (horizon as f64, m_max - m_min + 1.0);
        let cells = n * (n * m_max + 1.0) * nl;
        (cells, cells * nl)
    }

    /// Refuse a `step_spacing` whose search at `horizon` needs more than
    /// [`MAX_BUFFER_BYTES`](crate::error::MAX_BUFFER_BYTES) or
    /// [`MAX_SEARCH_WORK`], naming the finest spacing that fits.
    pub fn check_search_size(&self, step_passive: f64, horizon: usize) -> Result<(), Error> {
        let cell_bytes = (std::mem::size_of::<f64>() + std::mem::size_of::<usize>()) as f64;
        let fits = |d: f64| {
            let (cells, work) = Self {
                step_spacing: d,
                ..*self
            }
            .search_size(step_passive, horizon);
            cells * cell_bytes <= crate::error::MAX_BUFFER_BYTES && work <= MAX_SEARCH_WORK
        };
        // The finest fitting spacing, to 0.1 %, by bisection (the size falls
        // as the spacing grows).
        let finest = || {
            let (mut lo, mut hi) = (self.step_spacing, 0.1);
            for _ in 0..60 {
                let mid = (lo * hi).sqrt();
                if fits(mid) {
                    hi = mid
                } else {
                    lo = mid
                }
                if hi / lo < 1.001 {
                    break;
                }
            }
            // Rounded up to 3 digits; the size is a staircase in the
            // spacing (rounded grid indices), so check the quoted value.
            let mut d = crate::error::ceil_3_digits(hi);
            let unit = 10f64.powf(d.log10().floor() - 2.0);
            for _ in 0..100 {
                if fits(d) {
                    break;
                }
                d += unit;
            }
            d
        };
        let (cells, work) = self.search_size(step_passive, horizon);
        let what = format!("of the footholds-first search at horizon {horizon}");
        let d = self.step_spacing;
        crate::error::ensure_fits(
            "step_spacing",
            d,
            cells * cell_bytes,
            crate::error::MAX_BUFFER_BYTES,
            format!("bytes of tables {what}"),
            finest,
        )?;
        crate::error::ensure_fits(
            "step_spacing",
            d,
            work,
            MAX_SEARCH_WORK,
            format!("inner updates per step {what}"),
            finest,
        )?;
        Ok(())
    }
}

/// The footholds-first controller.
#[derive(Clone, Debug)]
pub struct FootholdsFirst {
    settings: FootholdsFirstSettings,
    model: CompassGait,
    horizon: usize,
    w_terrain: f64,
    x_ref: Section,
    step_passive: f64,
    a: SMatrix<f64, 4, 4>,
    b: SMatrix<f64, 4, 6>,
    w: SMatrix<f64, 4, 4>,
    h: SMatrix<f64, 6, 6>,
    lower: Controls,
    upper: Controls,
}

impl FootholdsFirst {
    /// Linearise the walker at its passive gait (analytic, accurate) and
    /// set up the fixed tracking QP; the search plans `mpc.horizon` steps.
    pub fn new(
        walker: &Walker,
        mpc: &MpcSettings,
        settings: &FootholdsFirstSettings,
    ) -> Result<FootholdsFirst, Error> {
        settings.check_search_size(walker.gait().step_length, mpc.horizon)?;
        Self::with_search_horizon(walker, mpc, settings, mpc.horizon)
    }

    /// The fixed tracker alone, with the default settings, for a controller
    /// that only tracks ([`FootholdsFirst::track`]; the unified controller's
    /// recovery starts): its search plans one step, so its tables stay
    /// small at any MPC horizon (at the default spacing the search's tables
    /// outgrow their limit above a horizon of about 109).
    pub fn tracker(walker: &Walker, mpc: &MpcSettings) -> Result<FootholdsFirst, Error> {
        Self::with_search_horizon(walker, mpc, &FootholdsFirstSettings::default(), 1)
    }

    fn with_search_horizon(
        walker: &Walker,
        mpc: &MpcSettings,
        settings: &FootholdsFirstSettings,
        horizon: usize,
    ) -> Result<FootholdsFirst, Error> {
        settings.validate()?;
        let gait = walker.gait();
        let (_, jac) = walker.linearize(Linearizer::Analytic, &gait.section, &Controls::zeros())?;
        let jac = jac.ok_or_else(|| Error::Numerical {
            what: "footholds-first tracker",
            reason: "no linearisation at the passive gait".into(),
        })?;
        let c = &mpc.cost;
        let r = SMatrix::<f64, 6, 6>::from_diagonal(&SVector::from([
            c.r_impulse,
            c.r_impulse,
            c.r_kp,
            c.r_kp,
            c.r_kd,
            c.r_kd,
        ]));
        let w = SMatrix::<f64, 4, 4>::from_diagonal(&SVector::from([
            settings.q_theta,
            settings.q_rate,
            settings.q_rate,
            0.0,
        ]));
        let h = jac.b.transpose() * w * jac.b + r;
        let (lower, upper) = walker.model().bounds().vectors();
        Ok(FootholdsFirst {
            settings: *settings,
            model: walker.model().clone(),
            horizon,
            w_terrain: c.w_terrain,
            x_ref: gait.section,
            step_passive: gait.step_length,
            a: jac.a,
            b: jac.b,
            w,
            h: (h + h.transpose()) * 0.5,
            lower,
            upper,
        })
    }

    /// Footholds `f_0 … f_N` (the first is the current stance toe) chosen by
    /// the discrete search on `view`, from the measured state `x`.
    pub fn search<F: FootholdCost>(&self, x: &Section, view: &F) -> Vec<f64> {
        let s = &self.settings;
        let l_prev = self.model.step_length(&self.model.lift(x));
        let f0 = x[3] + l_prev;
        let d = s.step_spacing;
        let m_min = (s.step_min_fraction * self.step_passive / d)
            .round()
            .max(1.0) as usize;
        let m_max = ((s.step_max_fraction * self.step_passive / d).round() as usize).max(m_min);
        let nl = m_max - m_min + 1;
        let len = |j: usize| (m_min + j) as f64 * d;
        let n = self.horizon;
        let np = n * m_max + 1;
        // The terrain cost of each grid foothold, once (not once per transition).
        let terrain: Vec<f64> = (0..np)
            .map(|p| self.w_terrain * view.cost(f0 + p as f64 * d))
            .collect();
        let stage = |p: usize, l: f64, l_before: f64| {
            terrain[p]
                + s.w_nominal * (l - self.step_passive).powi(2)
                + s.w_change * (l - l_before).powi(2)
        };
        // value[k][p * nl + j]: best cost of reaching foothold index p after
        // k + 1 steps with last length index j; back[k][..]: the previous j.
        let mut value = vec![vec![f64::INFINITY; np * nl]; n];
        let mut back = vec![vec![usize::MAX; np * nl]; n];
        for j in 0..nl {
            let p = m_min + j;
            value[0][p * nl + j] = stage(p, len(j), l_prev);
        }
        for k in 1..n {
            let (done, rest) = value.split_at_mut(k);
            let (prev, cur) = (&done[k - 1], &mut rest[0]);
            for p in 0..np {
                for j in 0..nl {
                    let v = prev[p * nl + j];
                    if !v.is_finite() {
                        continue;
                    }
                    for j2 in 0..nl {
                        let p2 = p + m_min + j2;
                        if p2 >= np {
                            break;
                        }
                        let total = v + stage(p2, len(j2), len(j));
                        let slot = p2 * nl + j2;
                        if total < cur[slot] {
                            cur[slot] = total;
                            back[k][slot] = j;
                        }
                    }
                }
            }
        }
        let last = &value[n - 1];
        let mut best = (0..np * nl)
            .min_by(|&a, &b| last[a].total_cmp(&last[b]))
            .unwrap_or(0);
        let mut lengths = vec![0.0; n];
        for k in (0..n).rev() {
            let (p, j) = (best / nl, best % nl);
            lengths[k] = len(j);
            if k > 0 {
                let jp = back[k][best];
                best = (p - m_min - j) * nl + jp.min(nl - 1);
            }
        }
        let mut footholds = Vec::with_capacity(n + 1);
        footholds.push(f0);
        for l in lengths {
            footholds.push(footholds.last().copied().unwrap_or(f0) + l);
        }
        footholds
    }

    /// The fixed tracker's control from `x` for a next step of `l_target` [m].
    pub fn track(&self, x: &Section, l_target: f64) -> Controls {
        let l = self.model.params().l;
        let gamma = self.model.params().slope;
        let theta_target = gamma + (l_target / (2.0 * l)).clamp(-1.0, 1.0).asin();
        let mut dx = x - self.x_ref;
        dx[3] = 0.0;
        let mut target = SVector::<f64, 4>::zeros();
        target[0] = theta_target - self.x_ref[0];
        let g = self.b.transpose() * self.w * (self.a * dx - target);
        let u = match solve_box_qp(
            &self.h,
            &g,
            &self.lower,
            &self.upper,
            &Controls::zeros(),
            &BoxQpSettings::default(),
        ) {
            Ok(qp) => qp.x,
            Err(_) => Controls::zeros(),
        };
        clamp(&u, &self.lower, &self.upper)
    }

    /// The tracker's feedback `u = K δx` about the passive gait, bounds
    /// aside (the unconstrained QP: `K = −H⁻¹ Bᵀ W A`, no column for `p`):
    /// the fixed closed loop the estimate's margins are propagated through.
    pub fn feedback_gain(&self) -> SMatrix<f64, 6, 4> {
        let mut a = self.a;
        a.set_column(3, &SVector::<f64, 4>::zeros());
        match self.h.cholesky() {
            Some(c) => -(c.solve(&(self.b.transpose() * self.w * a))),
            None => SMatrix::zeros(),
        }
    }

    /// The passive step length [m].
    pub fn passive_step(&self) -> f64 {
        self.step_passive
    }
}

impl Controller for FootholdsFirst {
    fn name(&self) -> &'static str {
        "footholds-first-lqr"
    }

    /// Search the footholds on `view`, then track the first one.
    fn decide(&mut self, x: &Section, view: &dyn FootholdCost) -> Result<Decision, Error> {
        let footholds = self.search(x, &view);
        let u = self.track(x, footholds[1] - footholds[0]);
        Ok(Decision {
            footholds,
            ..Decision::open_loop(u)
        })
    }
}
