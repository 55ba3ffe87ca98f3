//! The search's grid: the terrain cost the controller sees, sampled once per
//! replan at absolute positions `s_i = i d`, the record of what it was at the
//! previous replan (to tell whether the map changed), and the dynamic
//! programme over footholds on it.
//!
//! Symbols: `d` grid spacing [m], `f_0` the foothold of the step being
//! taken [m], `f_k` searched footholds [m], `L_k = f_k − f_{k−1}` step
//! lengths [m] within the reach `[lo, hi]`, `L*` the passive step [m],
//! `c` the terrain cost [–], `w_terrain` [–], `w_nominal` [1/m²].
//!
//! The DP minimises `J = Σ_k w_terrain c(f_k) + w_nominal (L_k − L*)²` over
//! `f_1 … f_K` on the grid; `f_1` is the first grid point after `f_0` that
//! the reach allows, so the first step is any length in `[lo, hi]` (off the
//! grid) and the later ones multiples of `d`. The same `J` scores any
//! foothold sequence ([`objective`]), which is how the incumbent plan is
//! compared with the search's optimum.

use crate::cost::FootholdCost;

/// A change of the sampled cost above this (absolute, [–]) counts as a
/// change of the map: far below any cost that moves a foothold, far above
/// the interpolant's rounding.
const CHANGE_TOLERANCE: f64 = 1e-6;

/// `J` of the footholds `fs` (the first is `f_0`, fixed) on `view`.
pub(super) fn objective<F: FootholdCost>(
    fs: impl Iterator<Item = f64>,
    view: &F,
    w_terrain: f64,
    w_nominal: f64,
    step_passive: f64,
) -> f64 {
    let mut total = 0.0;
    let mut last = f64::NAN;
    for f in fs {
        if last.is_finite() {
            total += w_terrain * view.cost(f) + w_nominal * (f - last - step_passive).powi(2);
        }
        last = f;
    }
    total
}

/// The sampled grid and the DP's tables, allocated once for `np` points and
/// `n_steps` searched footholds.
#[derive(Clone, Debug)]
pub(super) struct Grid {
    d: f64,
    np: usize,
    /// Absolute index of point 0 of `cost` and whether a sample exists.
    origin: i64,
    sampled: bool,
    /// `cost[p]` = `c(s_{origin + p})` at this replan.
    cost: Vec<f64>,
    /// The previous replan's samples (swapped with `cost`).
    previous: Vec<f64>,
    /// `value[k * np + p]`, `back[k * np + p]`: the DP's cost-to-come and
    /// the previous point (`u32::MAX`: from `f_0`).
    value: Vec<f64>,
    back: Vec<u32>,
    /// `kernel[m_top − m]`: the stage cost of a step of `m` grid spacings,
    /// longest step first (the order of the points behind a point).
    kernel: Vec<f64>,
}

impl Grid {
    /// Buffers for `n_steps` footholds with steps up to `max_step` [m].
    pub(super) fn new(d: f64, n_steps: usize, max_step: f64) -> Grid {
        let m_max = ((max_step / d).ceil() as usize).max(1);
        let np = n_steps.max(1) * m_max + 2;
        Grid {
            d,
            np,
            origin: 0,
            sampled: false,
            cost: vec![0.0; np],
            previous: vec![0.0; np],
            value: vec![f64::INFINITY; n_steps.max(1) * np],
            back: vec![u32::MAX; n_steps.max(1) * np],
            kernel: vec![0.0; np],
        }
    }

    /// Position of point `p` [m].
    fn position(&self, p: usize) -> f64 {
        (self.origin + p as i64) as f64 * self.d
    }

    /// Sample `view` on the points after `f0`; returns whether the map
    /// changed since the previous sample: a point seen both times whose
    /// cost moved, or a point seen for the first time with a cost (new
    /// terrain revealed ahead; unseen terrain counts as free).
    pub(super) fn sample<F: FootholdCost>(&mut self, f0: f64, view: &F) -> bool {
        std::mem::swap(&mut self.cost, &mut self.previous);
        let (old_origin, had) = (self.origin, self.sampled);
        self.origin = (f0 / self.d).floor() as i64 + 1;
        self.sampled = true;
        // A first sample has nothing to compare with: no change.
        let mut changed = false;
        for p in 0..self.np {
            let c = view.cost(self.position(p));
            self.cost[p] = c;
            let q = self.origin + p as i64 - old_origin;
            let before = match usize::try_from(q) {
                Ok(q) if q < self.np => self.previous[q],
                _ => 0.0,
            };
            if !had {
                continue;
            }
            // A NaN cost (never from a valid map) counts as a change too.
            changed |= (c - before).abs() > CHANGE_TOLERANCE || c.is_nan();
        }
        changed
    }

    /// The DP from `f0` over `n_steps` footholds with step lengths in
    /// `[lo, hi]`, on the last sample; writes the optimum into `out[..]`
    /// (`out[k]` = `f_{k+1}`) and returns its `J` (infinite: nothing
    /// reachable).
    #[allow(clippy::too_many_arguments)]
    pub(super) fn search(
        &mut self,
        f0: f64,
        (lo, hi): (f64, f64),
        step_passive: f64,
        w_terrain: f64,
        w_nominal: f64,
        out: &mut [f64],
    ) -> f64 {
        let n_steps = out.len().min(self.value.len() / self.np);
        out.fill(f64::NAN);
        if n_steps == 0 || lo.is_nan() || hi.is_nan() || lo > hi {
            return f64::INFINITY;
        }
        let d = self.d;
        let np = self.np;
        let m_min = ((lo / d).ceil() as usize).max(1);
        let m_max = ((hi / d).floor() as usize).max(m_min);
        let stage_len = |l: f64| w_nominal * (l - step_passive).powi(2);
        let m_top = m_max.min(np - 1);
        for m in m_min..=m_top {
            self.kernel[m_top - m] = stage_len(m as f64 * d);
        }
        self.value[..n_steps * np].fill(f64::INFINITY);
        self.back[..n_steps * np].fill(u32::MAX);
        // Points reachable at stage k: [first + k m_min, last + k m_max].
        let (mut first, mut last) = (np, 0);
        for p in 0..np {
            let l = self.position(p) - f0;
            if (lo..=hi).contains(&l) {
                self.value[p] = w_terrain * self.cost[p] + stage_len(l);
                (first, last) = (first.min(p), p);
            }
        }
        if first > last {
            return f64::INFINITY;
        }
        for k in 1..n_steps {
            let (done, rest) = self.value.split_at_mut(k * np);
            let prev = &done[(k - 1) * np..];
            let cur = &mut rest[..np];
            let back = &mut self.back[k * np..(k + 1) * np];
            let reachable = (first + k * m_min).min(np)..(last + k * m_max + 1).min(np);
            for p2 in reachable {
                let top = m_top.min(p2);
                if top < m_min {
                    continue;
                }
                let (v, m) = first_min(
                    &prev[p2 - top..=p2 - m_min],
                    &self.kernel[m_top - top..=m_top - m_min],
                );
                if v.is_finite() {
                    cur[p2] = v + w_terrain * self.cost[p2];
                    back[p2] = (p2 - m_min - m) as u32;
                }
            }
        }
        let last = &self.value[(n_steps - 1) * np..n_steps * np];
        let mut p = (0..np)
            .min_by(|&a, &b| last[a].total_cmp(&last[b]))
            .unwrap_or(0);
        let total = last[p];
        if !total.is_finite() {
            return total;
        }
        for k in (0..n_steps).rev() {
            out[k] = self.position(p);
            p = self.back[k * np + p] as usize;
        }
        total
    }
}

/// `min_i (before[len − 1 − i] + kernel[len − 1 − i])` and the first `i`
/// that attains it (`f64::INFINITY` if none is finite): the DP's inner
/// loop, `before` the cost-to-come of the points behind in position order,
/// `kernel` the step costs in the same order (longest step first), `i` the
/// step's excess over the shortest. Two passes: the minimum in eight
/// independent lanes (no index to carry, so the compiler vectorises it),
/// then the last position that attains it, the same sum recomputed, so the
/// value and the index are those of one scan in step order.
fn first_min(before: &[f64], kernel: &[f64]) -> (f64, usize) {
    const LANES: usize = 8;
    let len = before.len().min(kernel.len());
    let (before, kernel) = (&before[..len], &kernel[..len]);
    let mut lanes = [f64::INFINITY; LANES];
    let (b_chunks, k_chunks) = (before.chunks_exact(LANES), kernel.chunks_exact(LANES));
    let (b_rest, k_rest) = (b_chunks.remainder(), k_chunks.remainder());
    for (b, k) in b_chunks.zip(k_chunks) {
        for l in 0..LANES {
            let v = b[l] + k[l];
            lanes[l] = if v < lanes[l] { v } else { lanes[l] };
        }
    }
    let mut best = f64::INFINITY;
    for (b, k) in b_rest.iter().zip(k_rest) {
        let v = b + k;
        best = if v < best { v } else { best };
    }
    for v in lanes {
        best = if v < best { v } else { best };
    }
    if best == f64::INFINITY {
        return (f64::INFINITY, usize::MAX);
    }
    match (0..len).rev().find(|&j| before[j] + kernel[j] == best) {
        Some(j) => (before[j] + kernel[j], len - 1 - j),
        None => (f64::INFINITY, usize::MAX),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::LocalQuadratic;

    struct Band(f64, f64);
    impl FootholdCost for Band {
        fn cost(&self, p: f64) -> f64 {
            if (self.0..=self.1).contains(&p) {
                10.0
            } else {
                0.0
            }
        }
        fn local(&self, p0: f64) -> LocalQuadratic {
            LocalQuadratic {
                p0,
                value: self.cost(p0),
                slope: 0.0,
                curvature: 0.0,
            }
        }
        // Searched without a spread.
        fn smoothed(&self, p0: f64, _sigma: f64) -> LocalQuadratic {
            self.local(p0)
        }
    }

    /// The DP's optimum scores the same under [`objective`], and no
    /// sequence it could have chosen (here: the passive one) scores less.
    #[test]
    fn the_search_optimum_is_scored_like_any_sequence_and_beats_the_passive_one() {
        let mut g = Grid::new(0.01, 6, 0.75);
        let view = Band(2.0, 2.6);
        assert!(!g.sample(0.5, &view), "a first sample is no change");
        let mut out = [0.0; 6];
        let j = g.search(0.5, (0.3, 0.74), 0.535, 10.0, 10.0, &mut out);
        let again = objective(
            std::iter::once(0.5).chain(out.iter().copied()),
            &view,
            10.0,
            10.0,
            0.535,
        );
        assert!((j - again).abs() < 1e-9, "{j} {again}");
        let passive = objective(
            (0..7).map(|k| 0.5 + 0.535 * k as f64),
            &view,
            10.0,
            10.0,
            0.535,
        );
        assert!(passive > 10.0 && j < 1.0, "{passive} {j} {out:?}");
        assert!(out.iter().all(|f| !(2.0..=2.6).contains(f)), "{out:?}");
    }

    /// The two-pass minimum against one scan in step order (first strict
    /// minimum wins), with ties, infinities and NaNs, at every length.
    #[test]
    fn the_two_pass_minimum_is_the_first_of_one_scan() {
        let mut seed = 7_u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
            (seed >> 33) as usize
        };
        for len in 0..40 {
            for _ in 0..50 {
                let pick = |r: usize| match r % 7 {
                    0 => f64::INFINITY,
                    1 => f64::NAN,
                    2 => 0.0,
                    3 => -0.0,
                    r => (r % 3) as f64 * 0.25,
                };
                let before: Vec<f64> = (0..len).map(|_| pick(next())).collect();
                let kernel: Vec<f64> = (0..len).map(|_| pick(next()).abs().min(1.0)).collect();
                let mut want = (f64::INFINITY, usize::MAX);
                for i in 0..len {
                    let v = before[len - 1 - i] + kernel[len - 1 - i];
                    if v < want.0 {
                        want = (v, i);
                    }
                }
                let got = first_min(&before, &kernel);
                assert_eq!(got.1, want.1, "{before:?} {kernel:?}");
                assert_eq!(got.0.to_bits(), want.0.to_bits(), "{before:?} {kernel:?}");
            }
        }
    }

    /// The same map seen one step later is no change; a cost revealed
    /// ahead or a cost moved on seen ground is.
    #[test]
    fn the_map_changes_only_when_its_cost_does() {
        let mut g = Grid::new(0.01, 6, 0.75);
        assert!(!g.sample(0.5, &Band(20.0, 20.6)));
        assert!(!g.sample(1.035, &Band(20.0, 20.6)), "same map, next step");
        assert!(g.sample(1.57, &Band(4.0, 4.2)), "a band revealed");
        assert!(!g.sample(1.57, &Band(4.0, 4.2)));
        assert!(g.sample(1.57, &Band(4.1, 4.2)), "a band moved");
    }
}
