//! The iLQR's [`Dynamics`] for any [`HybridModel`]: one step of its return
//! map, linearised by [`Linearizer::Analytic`] (the saltation of every phase
//! transition included). No model type appears here; the compass gait's
//! planner adds the viability margins on top (`planner.rs`), a model
//! without such margins plans through this directly (the SLIP,
//! `slip_plan.rs`).
//!
//! `ND = NX + NU` (the dual directions `ReturnMap::linearize` checks).

use crate::hybrid::HybridModel;
use crate::ilqr::Dynamics;
use crate::integrate::Settings;
use crate::linearize::Linearizer;
use crate::return_map::ReturnMap;
use nalgebra::{SMatrix, SVector};

/// A model's return map as planning dynamics. A fall is `None`.
#[derive(Clone, Copy, Debug)]
pub struct ModelDynamics<'a, M, const NQ: usize, const ND: usize> {
    pub map: ReturnMap<'a, M>,
}

impl<'a, M, const NQ: usize, const ND: usize> ModelDynamics<'a, M, NQ, ND> {
    pub fn new(model: &'a M, settings: Settings) -> Self {
        ModelDynamics {
            map: ReturnMap::new(model, settings),
        }
    }
}

impl<M, const NQ: usize, const NX: usize, const NU: usize, const ND: usize> Dynamics<NX, NU>
    for ModelDynamics<'_, M, NQ, ND>
where
    M: HybridModel<NQ, NX, NU>,
{
    fn step(&self, x: &SVector<f64, NX>, u: &SVector<f64, NU>) -> Option<SVector<f64, NX>> {
        self.map.step::<NQ, NX, NU>(x, u).impact().map(|s| s.x_next)
    }

    fn linearize(
        &self,
        x: &SVector<f64, NX>,
        u: &SVector<f64, NU>,
    ) -> Option<(SVector<f64, NX>, SMatrix<f64, NX, NX>, SMatrix<f64, NX, NU>)> {
        let (outcome, jac) = self
            .map
            .linearize::<NQ, NX, NU, ND>(Linearizer::Analytic, x, u)
            .ok()?;
        let (step, jac) = (outcome.impact()?, jac?);
        Some((step.x_next, jac.a, jac.b))
    }

    fn control_bounds(&self) -> (SVector<f64, NU>, SVector<f64, NU>) {
        self.map.model.control_bounds()
    }
}
