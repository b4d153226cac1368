//! F1 for one region with the other regions' targets held (section 3.4).

use std::sync::{Arc, Mutex};

use nalgebra::DVector;
use sketchface_core::{LandmarkFit, LinearFit, PreparedFit, Result, Vec3};
use sketchface_geometry::box_qp::FactorCache;

/// The joint F1, seen from one region: its targets vary, the others' stay.
pub struct RegionFit<'a> {
    joint: &'a dyn PreparedFit,
    lin: Option<&'a LinearFit>,
    offset: usize,
    count: usize,
    all: Vec<Vec3>,
    /// The last bounded solution: the next nearby candidate starts from it.
    last: std::sync::Mutex<Option<Vec<f64>>>,
    factors: Arc<Mutex<FactorCache>>,
}

impl<'a> RegionFit<'a> {
    /// Region landmarks `offset..offset + count` of the joint set; `all`
    /// holds every landmark's current target.
    /// `factors` caches factorisations of the joint Hessian's free blocks.
    pub fn new(
        joint: &'a dyn PreparedFit,
        lin: Option<&'a LinearFit>,
        offset: usize,
        count: usize,
        all: &[Vec3],
        factors: Arc<Mutex<FactorCache>>,
    ) -> Self {
        Self { joint, lin, offset, count, all: all.to_vec(), last: std::sync::Mutex::new(None), factors }
    }
}

impl LandmarkFit for RegionFit<'_> {
    fn landmark_count(&self) -> usize {
        self.count
    }

    fn fit(&self, targets: &[Vec3]) -> Result<Vec<Vec3>> {
        let mut all = self.all.clone();
        all[self.offset..self.offset + self.count].copy_from_slice(targets);
        let start = self.last.lock().ok().and_then(|l| l.clone());
        let w = self.joint.solve(&all, start.as_deref())?;
        if let Ok(mut l) = self.last.lock() {
            *l = Some(w.clone());
        }
        Ok(self.joint.landmark_positions(&w)[self.offset..self.offset + self.count].to_vec())
    }

    fn factor_cache(&self) -> Option<Arc<dyn std::any::Any + Send + Sync>> {
        self.lin.is_some().then(|| Arc::clone(&self.factors) as Arc<dyn std::any::Any + Send + Sync>)
    }

    fn linear(&self) -> Option<LinearFit> {
        let lin = self.lin?;
        let (r0, r1) = (3 * self.offset, 3 * (self.offset + self.count));
        let m3 = 3 * self.all.len();
        // The held regions' part folds into the constant.
        let mut held = DVector::from_fn(m3, |r, _| self.all[r / 3][r % 3]);
        for r in r0..r1 {
            held[r] = 0.0;
        }
        let g0 = &lin.g0 + &lin.g * held;
        Some(LinearFit {
            g: lin.g.columns(r0, r1 - r0).into_owned(),
            g0,
            d: lin.d.rows(r0, r1 - r0).into_owned(),
            b0: lin.b0.rows(r0, r1 - r0).into_owned(),
            h: lin.h.clone(),
            lower: lin.lower.clone(),
            upper: lin.upper.clone(),
        })
    }
}
