//! A studio's own sketchface plugins:
//!
//! - `studio.smooth`, a deformer: F2 (`deform.lse`), then a few passes that
//!   smooth the correction F2 made (its displacement from F1) over the
//!   ROI's free vertices, the landmarks and the ROI's rim held, so a
//!   correction past the blendshapes' reach bends the skin more evenly;
//! - `studio.even`, a correspondence strategy: the landmarks spread evenly
//!   along the stroke by arc length (the baseline a studio compares the
//!   paper's search against).
//!
//! [`app`] is sketchface's shipped plugins with these two added; the binary
//! `studio-sketchface` runs every command on it.

use std::sync::Arc;

use sketchface::core::{
    Correspondence, CorrespondenceProblem, CorrespondenceStrategy, DeformResult, DeformSetup, Deformer, Error, ParamDefault, ParamSpec,
    PreparedDeform, Registry, Result, Vec3,
};

/// Registers `studio.smooth` and `studio.even`.
/// `studio.smooth` delegates to the `deform.lse` of the registry it is
/// registered in (a studio that replaced it gets its own), so register
/// sketchface's shipped plugins first ([`sketchface::App::default`] does).
pub fn plugin(registry: &mut Registry) {
    let smooth = Smooth::over(registry);
    registry.register_deformer(Arc::new(smooth));
    registry.register_correspondence(Arc::new(Even));
}

/// sketchface's shipped plugins and the studio's.
pub fn app() -> sketchface::App {
    sketchface::App::default().add_plugin(plugin)
}

/// F2, then the correction smoothed.
pub struct Smooth {
    /// The registry's `deform.lse`, found when registered; `None` when that
    /// registry had none (preparing then says so).
    lse: Option<Arc<dyn Deformer>>,
    /// Its own two parameters, then `deform.lse`'s, which it passes on. Jobs
    /// set them as `deformer: #{ id: "studio.smooth", passes: 3, falloff: 0.6 }`.
    params: Vec<ParamSpec>,
}

/// `studio.smooth`'s own parameters.
static PASSES: ParamSpec = ParamSpec::integer("passes", ParamDefault::Number(2.0), 0, 100, "smoothing passes over F2's correction");
static STRENGTH: ParamSpec = ParamSpec::number("strength", 0.5, 1e-3, 1.0, "how far each pass moves a vertex toward its neighbours' mean");

impl Smooth {
    /// `studio.smooth` over `registry`'s `deform.lse`.
    pub fn over(registry: &Registry) -> Self {
        let lse = registry.deformer("deform.lse").ok();
        let mut params = vec![PASSES, STRENGTH];
        if let Some(lse) = &lse {
            params.extend_from_slice(lse.params());
        }
        Self { lse, params }
    }
}

struct PreparedSmooth {
    inner: Box<dyn PreparedDeform>,
    /// Per vertex, its neighbours (method vertices, welded copies as one).
    neighbours: Vec<Vec<u32>>,
    /// The vertices the passes move: in the ROI, not constrained, not on
    /// the ROI's rim.
    free: Vec<u32>,
    /// Each vertex's representative (welded copies move together).
    rep: Vec<u32>,
    passes: usize,
    strength: f64,
}

impl Deformer for Smooth {
    fn id(&self) -> &'static str {
        "studio.smooth"
    }

    fn description(&self) -> &'static str {
        "the studio's F2: deform.lse, then `passes` (2) passes smoothing its correction by `strength` (0.5), landmarks and the ROI's rim held"
    }

    fn params(&self) -> &[ParamSpec] {
        &self.params
    }

    fn prepare(&self, setup: &DeformSetup<'_>) -> Result<Box<dyn PreparedDeform>> {
        setup.params.validate(self.id(), self.params())?;
        let passes = setup.params.get_number(self.id(), &PASSES)?;
        let strength = setup.params.get_number(self.id(), &STRENGTH)?;
        // F2's own parameters are passed on; ours are not its.
        let mut lse_params = sketchface::core::Params::default();
        for (k, v) in &setup.params.0 {
            if k != PASSES.name && k != STRENGTH.name {
                lse_params = lse_params.with(k, v.clone());
            }
        }
        let Some(lse) = &self.lse else {
            return Err(Error::invalid(
                self.id(),
                "its registry has no `deform.lse` to delegate to",
                "register sketchface's shipped plugins before the studio's (sketchface::App::default().add_plugin(studio_plugin::plugin))",
            ));
        };
        let inner = lse.prepare(&DeformSetup { rig: setup.rig, constrained: setup.constrained, roi: setup.roi, params: &lse_params })?;
        let rig = setup.rig;
        let n = rig.vertex_count();
        let rep: Vec<u32> = (0..n as u32).map(|v| rig.representative(v)).collect();
        let mut neighbours = vec![Vec::new(); n];
        for t in rig.neutral.topology.triangles() {
            for k in 0..3 {
                let (a, b) = (rep[t[k] as usize], rep[t[(k + 1) % 3] as usize]);
                if a != b {
                    neighbours[a as usize].push(b);
                    neighbours[b as usize].push(a);
                }
            }
        }
        for list in &mut neighbours {
            list.sort_unstable();
            list.dedup();
        }
        let mut inside = vec![setup.roi.is_none(); n];
        for &v in setup.roi.unwrap_or(&[]) {
            inside[rep[v as usize] as usize] = true;
        }
        let mut held = vec![false; n];
        for &v in setup.constrained {
            held[rep[v as usize] as usize] = true;
        }
        let free: Vec<u32> = (0..n as u32)
            .filter(|&v| rep[v as usize] == v && inside[v as usize] && !held[v as usize])
            .filter(|&v| neighbours[v as usize].iter().all(|&u| inside[u as usize]))
            .collect();
        Ok(Box::new(PreparedSmooth { inner, neighbours, free, rep, passes: passes as usize, strength }))
    }
}

impl PreparedDeform for PreparedSmooth {
    fn solve(&self, input: &[Vec3], targets: &[Vec3], start_weights: Option<&[f64]>) -> Result<DeformResult> {
        let mut out = self.inner.solve(input, targets, start_weights)?;
        // The correction F2 made, smoothed (Jacobi passes of the umbrella
        // operator on the free vertices).
        let mut d: Vec<Vec3> = out.positions.iter().zip(input).map(|(p, q)| p - q).collect();
        for _ in 0..self.passes {
            let next: Vec<(u32, Vec3)> = self
                .free
                .iter()
                .filter(|&&v| !self.neighbours[v as usize].is_empty())
                .map(|&v| {
                    let nb = &self.neighbours[v as usize];
                    let mean = nb.iter().map(|&u| d[u as usize]).sum::<Vec3>() / nb.len() as f64;
                    (v, d[v as usize] * (1.0 - self.strength) + mean * self.strength)
                })
                .collect();
            for (v, x) in next {
                d[v as usize] = x;
            }
        }
        for (v, p) in out.positions.iter_mut().enumerate() {
            *p = input[v] + d[self.rep[v] as usize];
        }
        Ok(out)
    }
}

/// Landmarks spread evenly along the stroke.
pub struct Even;

/// The point at arc length `s` along `points` (closed: around the loop).
fn at_length(points: &[Vec3], closed: bool, s: f64) -> Vec3 {
    let n = points.len();
    let segments = if closed { n } else { n - 1 };
    let mut left = s;
    for k in 0..segments {
        let (a, b) = (points[k], points[(k + 1) % n]);
        let len = (b - a).norm();
        if left <= len || k + 1 == segments {
            let t = if len > 0.0 { (left / len).clamp(0.0, 1.0) } else { 0.0 };
            return a + (b - a) * t;
        }
        left -= len;
    }
    points[n - 1]
}

impl CorrespondenceStrategy for Even {
    fn id(&self) -> &'static str {
        "studio.even"
    }

    fn description(&self) -> &'static str {
        "the studio's baseline: landmarks evenly spaced along the stroke by arc length (a closed chain starts at the stroke point nearest its first landmark)"
    }

    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        let stroke = &problem.stroke.points;
        let n = problem.chain_positions.len();
        if stroke.len() < 2 || n == 0 {
            return Err(Error::invalid(format!("region `{}`", problem.region), "a stroke of fewer than 2 points", "draw the stroke again"));
        }
        let closed = problem.stroke.closed;
        // A closed stroke starts where it comes nearest the first landmark.
        let start = if closed {
            (0..stroke.len())
                .min_by(|&a, &b| {
                    (stroke[a] - problem.chain_positions[0]).norm().total_cmp(&(stroke[b] - problem.chain_positions[0]).norm())
                })
                .unwrap_or(0)
        } else {
            0
        };
        let points: Vec<Vec3> = (0..stroke.len()).map(|k| stroke[(start + k) % stroke.len()]).collect();
        let segments = if closed { points.len() } else { points.len() - 1 };
        let total: f64 = (0..segments).map(|k| (points[(k + 1) % points.len()] - points[k]).norm()).sum();
        let step = if closed { total / n as f64 } else { total / (n.max(2) - 1) as f64 };
        let stroke_positions: Vec<f64> = (0..n).map(|k| (k as f64 * step) / total.max(f64::MIN_POSITIVE)).collect();
        let targets: Vec<Vec3> = (0..n).map(|k| at_length(&points, closed, k as f64 * step)).collect();
        // The paper's position term for these targets.
        let fitted = problem.fit.fit(&targets)?;
        let energy = fitted.iter().zip(&targets).map(|(p, t)| (p - t).norm_squared()).sum::<f64>() / problem.length_scale.powi(2);
        Ok(Correspondence { targets, stroke_positions, energy, candidates: 1 })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_spacing_along_an_open_and_a_closed_stroke() {
        let line = [Vec3::new(0.0, 0.0, 0.0), Vec3::new(3.0, 0.0, 0.0), Vec3::new(3.0, 3.0, 0.0)];
        for (s, want) in [
            (0.0, Vec3::new(0.0, 0.0, 0.0)),
            (1.5, Vec3::new(1.5, 0.0, 0.0)),
            (4.5, Vec3::new(3.0, 1.5, 0.0)),
            (6.0, Vec3::new(3.0, 3.0, 0.0)),
        ] {
            assert!((at_length(&line, false, s) - want).norm() < 1e-12, "{s}");
        }
        // Closed: the last side leads back to the start.
        assert!((at_length(&line, true, 6.0 + 3.0 * 2f64.sqrt() * 0.5) - Vec3::new(1.5, 1.5, 0.0)).norm() < 1e-9);
    }
}
