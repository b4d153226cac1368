//! Which shapes F1 may use: a job's or a rig script's `shapes: #{ only:
//! [...], exclude: [...] }`, names or glob patterns (`viseme_*`, `Fcl_?_*`),
//! and the blends a rig carries beside its basic shapes (visemes, VRM
//! presets), found by least squares ([`blends`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::rig::Rig;

/// A selection of a rig's shapes (see the module docs). Empty: every shape.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShapeSelection {
    /// Only these (names or patterns); `None`: every shape.
    #[serde(default)]
    pub only: Option<Vec<String>>,
    /// Not these (names or patterns), applied after `only`.
    #[serde(default)]
    pub exclude: Vec<String>,
}

impl ShapeSelection {
    /// Whether it selects every shape whatever the rig.
    pub fn is_all(&self) -> bool {
        self.only.is_none() && self.exclude.is_empty()
    }

    /// Whether `only` names `shape` (by name or pattern): how a job asks
    /// for a toggle, which F1 otherwise leaves out.
    pub fn names_in_only(&self, shape: &str) -> bool {
        self.only.as_ref().is_some_and(|only| only.iter().any(|p| wildmatch::WildMatch::new(p).matches(shape)))
    }

    /// Per shape of `rig`, whether F1 may use it.
    ///
    /// # Errors
    /// [`Error::Invalid`] naming `context` when a name or pattern matches no
    /// shape (with the nearest name), or when nothing is left.
    pub fn resolve(&self, rig: &Rig, context: &str) -> Result<Vec<bool>> {
        let names = rig.shape_names();
        let matching = |pattern: &str, key: &str| -> Result<Vec<bool>> {
            let m = wildmatch::WildMatch::new(pattern);
            let hits: Vec<bool> = names.iter().map(|n| m.matches(n)).collect();
            if !hits.iter().any(|&h| h) {
                let nearest = names
                    .iter()
                    .min_by_key(|n| strsim::levenshtein(&n.to_lowercase(), &pattern.to_lowercase()))
                    .map(|n| format!("; the nearest is `{n}`"))
                    .unwrap_or_default();
                return Err(Error::invalid(
                    context.to_owned(),
                    format!("shapes.{key}: `{pattern}` matches no shape of rig `{}`{nearest}", rig.name),
                    "name a shape of the rig (`sketchface info RIG` lists them) or a pattern with * and ?",
                ));
            }
            Ok(hits)
        };
        let mut keep = vec![self.only.is_none(); names.len()];
        if let Some(only) = &self.only {
            for p in only {
                for (k, h) in matching(p, "only")?.into_iter().enumerate() {
                    keep[k] |= h;
                }
            }
        }
        for p in &self.exclude {
            for (k, h) in matching(p, "exclude")?.into_iter().enumerate() {
                if h {
                    keep[k] = false;
                }
            }
        }
        if !names.is_empty() && !keep.iter().any(|&k| k) {
            return Err(Error::invalid(context.to_owned(), "shapes: the selection leaves no shape for F1", "exclude fewer shapes"));
        }
        Ok(keep)
    }
}

/// A shape the least squares explains by others.
#[derive(Clone, Debug, PartialEq)]
pub struct Blend {
    /// Its index in the rig.
    pub shape: usize,
    /// `|delta - best combination of the basis| / |delta|`.
    pub residual: f64,
    /// The basis shapes and their coefficients, largest first (those
    /// above 1e-6 in magnitude).
    pub of: Vec<(usize, f64)>,
}

/// The shapes that are blends of others: in order, the shapes `basic`
/// marks (names a rig standard knows) first, then the most local ones
/// (fewest moved vertices); each whose deltas the shapes kept before it
/// explain to within `tolerance` (relative residual) is a blend, the
/// others join the basis. With no `basic` shape, only exact blends count
/// (a VRM `blink` of `blink_l` and `blink_r`).
pub fn blends(rig: &Rig, basic: &[bool], tolerance: f64) -> Vec<Blend> {
    let n = rig.shapes.len();
    let g = gram(rig);
    let mut order: Vec<usize> = (0..n).filter(|&k| g[(k, k)] > 0.0).collect();
    order.sort_by_key(|&k| (!basic.get(k).copied().unwrap_or(false), rig.shapes[k].indices().len(), k));
    let mut basis: Vec<usize> = Vec::new();
    let mut out = Vec::new();
    for &s in &order {
        if let Some(b) = explain(&g, &basis, s).filter(|b| b.residual <= tolerance) {
            out.push(b);
            continue;
        }
        basis.push(s);
    }
    out.sort_by_key(|b| b.shape);
    out
}

/// Each of `shapes` explained by the whole of `basis` (least squares over
/// the deltas), whatever its residual: how near a blend of them it is.
pub fn explained_by(rig: &Rig, basis: &[usize], shapes: &[usize]) -> Vec<Blend> {
    let g = gram(rig);
    let basis: Vec<usize> = basis.iter().copied().filter(|&k| g[(k, k)] > 0.0).collect();
    shapes.iter().filter_map(|&s| if g[(s, s)] > 0.0 { explain(&g, &basis, s) } else { None }).collect()
}

/// Shape `s` as the least-squares blend of `basis` (`None` for an empty
/// basis or a singular one).
fn explain(g: &nalgebra::DMatrix<f64>, basis: &[usize], s: usize) -> Option<Blend> {
    if basis.is_empty() {
        return None;
    }
    let b = nalgebra::DMatrix::from_fn(basis.len(), basis.len(), |i, j| g[(basis[i], basis[j])]);
    let rhs = nalgebra::DVector::from_fn(basis.len(), |i, _| g[(basis[i], s)]);
    // A tiny ridge keeps a near-dependent basis solvable.
    let ridge = 1e-12 * b.diagonal().max();
    let b = b + nalgebra::DMatrix::identity(basis.len(), basis.len()) * ridge;
    let c = b.cholesky()?.solve(&rhs);
    let explained = rhs.dot(&c);
    let residual = ((g[(s, s)] - explained).max(0.0) / g[(s, s)]).sqrt();
    let mut of: Vec<(usize, f64)> = basis.iter().copied().zip(c.iter().copied()).filter(|(_, w)| w.abs() > 1e-6).collect();
    of.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
    Some(Blend { shape: s, residual, of })
}

/// The Gram matrix of the shapes' deltas (sparse dot products).
fn gram(rig: &Rig) -> nalgebra::DMatrix<f64> {
    let n = rig.shapes.len();
    // Gram matrix of the deltas (sparse dot products).
    let mut dense = vec![[0f32; 3]; rig.vertex_count()];
    let mut g = nalgebra::DMatrix::<f64>::zeros(n, n);
    for i in 0..n {
        for (v, d) in rig.shapes[i].indices().iter().zip(rig.shapes[i].deltas()) {
            dense[*v as usize] = *d;
        }
        for j in i..n {
            let dot: f64 = rig.shapes[j]
                .indices()
                .iter()
                .zip(rig.shapes[j].deltas())
                .map(|(v, e)| {
                    let d = dense[*v as usize];
                    (0..3).map(|c| d[c] as f64 * e[c] as f64).sum::<f64>()
                })
                .sum();
            g[(i, j)] = dot;
            g[(j, i)] = dot;
        }
        for v in rig.shapes[i].indices() {
            dense[*v as usize] = [0.0; 3];
        }
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Mesh, Shape, Topology, Vec3};
    use std::collections::BTreeMap;
    use std::sync::Arc;

    fn rig() -> Rig {
        let t = Arc::new(Topology::from_triangles("t", 4, &[[0, 1, 2], [0, 2, 3]]).unwrap());
        let p = vec![Vec3::zeros(), Vec3::x(), Vec3::new(1.0, 1.0, 0.0), Vec3::y()];
        let m = Mesh::new("t", p, t).unwrap();
        let s = |name: &str, d: [[f32; 3]; 4]| Shape::from_sparse(name, vec![0, 1, 2, 3], d.to_vec()).unwrap();
        let a = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        let b = [[0.0, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        let mix = [[0.5, 0.0, 0.0], [0.0, 1.4, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]];
        let other = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]];
        Rig::new(
            "r",
            m,
            vec![s("jawOpen", a), s("mouthSmile", b), s("viseme_aa", mix), s("viseme_O", other)],
            BTreeMap::new(),
            BTreeMap::new(),
        )
        .unwrap()
    }

    #[test]
    fn patterns_select_and_unknown_names_say_the_nearest() {
        let r = rig();
        let sel = ShapeSelection { only: None, exclude: vec!["viseme_*".into()] };
        assert_eq!(sel.resolve(&r, "job").unwrap(), [true, true, false, false]);
        let sel = ShapeSelection { only: Some(vec!["jaw*".into(), "viseme_O".into()]), exclude: vec![] };
        assert_eq!(sel.resolve(&r, "job").unwrap(), [true, false, false, true]);
        let e = ShapeSelection { only: None, exclude: vec!["mouthSmil".into()] }.resolve(&r, "job.rhai").unwrap_err().to_string();
        assert!(e.contains("job.rhai") && e.contains("`mouthSmil` matches no shape") && e.contains("nearest is `mouthSmile`"), "{e}");
        let e =
            ShapeSelection { only: Some(vec!["jawOpen".into()]), exclude: vec!["jaw*".into()] }.resolve(&r, "j").unwrap_err().to_string();
        assert!(e.contains("leaves no shape"), "{e}");
    }

    #[test]
    fn a_blend_of_basic_shapes_is_found_with_its_mix() {
        let r = rig();
        let found = blends(&r, &[true, true, false, false], 0.01);
        assert_eq!(found.len(), 1, "{found:?}");
        assert_eq!(found[0].shape, 2);
        assert!(found[0].residual < 1e-4, "{found:?}");
        let w: BTreeMap<usize, f64> = found[0].of.iter().copied().collect();
        assert!((w[&0] - 0.5).abs() < 1e-6 && (w[&1] - 0.7).abs() < 1e-6, "{w:?}");
        // Nothing marked basic: the most local first, still the same blend.
        assert_eq!(blends(&r, &[false; 4], 0.01).iter().map(|b| b.shape).collect::<Vec<_>>(), [2]);
    }
}
