//! The built-in blendshapes, each a smooth, local motion of the neutral head.
//!
//! Mouth and brow shapes move vertices in the local surface frame (out
//! along the surface, up, along the normal) with Gaussian falloff; the jaw
//! rotates the lower face about a hinge; the lid shapes slide the lids along
//! the surface, so a blink closes the lid opening onto the lower lid.

use sketchface_core::Vec3;

use crate::chart::{Head, Kind, Vertex, gauss, smoothstep};

/// Local frame at a vertex: (out along +x on the surface, up, normal).
fn frame(head: &Head, v: &Vertex) -> (Vec3, Vec3, Vec3) {
    let n = head.base_normal(v.phi, v.theta);
    let ex = Vec3::y().cross(&n);
    let ex = if ex.norm() > 1e-9 { ex.normalize() } else { Vec3::x() };
    let up = n.cross(&ex);
    (ex, up, n)
}

/// How much a bag vertex follows the lip it hangs from.
fn bag_follow(kind: Kind) -> f64 {
    match kind {
        Kind::Bag { ring, .. } => (1.0 - 0.2 * ring as f64).max(0.0),
        _ => 1.0,
    }
}

/// A shape from a displacement in the local frame: `f(vertex) -> (out, up, normal)`.
fn local_motion(head: &Head, neutral: &[Vec3], f: impl Fn(&Vertex) -> (f64, f64, f64)) -> Vec<Vec3> {
    head.vertices
        .iter()
        .zip(neutral)
        .map(|(v, p)| {
            let (a, b, c) = f(v);
            if a == 0.0 && b == 0.0 && c == 0.0 {
                return *p;
            }
            let (ex, up, n) = frame(head, v);
            p + (ex * a + up * b + n * c) * bag_follow(v.kind)
        })
        .collect()
}

fn jaw_open(head: &Head, neutral: &[Vec3]) -> Vec<Vec3> {
    let tm = head.layout().mouth_theta;
    let pc = head.mouth_corner_phi();
    let lip_weight = |phi: f64| {
        let t = ((phi + pc) / (2.0 * pc)).clamp(0.0, 1.0);
        let inside = 0.35 + 0.65 * (std::f64::consts::PI * t).sin().max(0.0).powf(0.8);
        if phi.abs() <= pc { inside } else { 0.35 * (1.0 - smoothstep(pc, pc + 10.0, phi.abs())) }
    };
    let weight = |v: &Vertex| -> f64 {
        // Smooth in space (not in angles, which crowd at the pole under the chin).
        let lateral = smoothstep(-4.0, 4.0, head.base(v.phi, v.theta).z);
        match v.kind {
            Kind::Bag { ring, u } => {
                // Follow the lip point the bag hangs from, less with depth.
                let fade = 1.0 - 0.15 * ring as f64;
                let lip = if u < 0.0 {
                    lip_weight(v.phi)
                } else if u > 0.0 {
                    0.35 * gauss(v.phi.abs() - pc, 2.5)
                } else {
                    0.35
                };
                lip * fade
            }
            Kind::LipUpper => 0.35 * gauss(v.phi.abs() - pc, 2.5),
            Kind::LipLower => lip_weight(v.phi),
            Kind::Skin if v.theta >= tm => {
                let w = lip_weight(v.phi) + (1.0 - lip_weight(v.phi)) * smoothstep(tm, tm + 8.0, v.theta);
                w * lateral
            }
            Kind::Skin => 0.35 * gauss(v.phi.abs() - pc, 2.5) * gauss(v.theta - tm, 2.5),
        }
    };
    let pivot = Vec3::new(0.0, -1.5, -1.0);
    let angle = 16f64.to_radians();
    head.vertices
        .iter()
        .zip(neutral)
        .map(|(v, p)| {
            let a = angle * weight(v);
            let r = p - pivot;
            let (s, c) = a.sin_cos();
            pivot + Vec3::new(r.x, r.y * c - r.z * s, r.y * s + r.z * c)
        })
        .collect()
}

fn corner_falloff(head: &Head, v: &Vertex, side: f64, width: f64) -> f64 {
    let tm = head.layout().mouth_theta;
    gauss(side * v.phi - head.mouth_corner_phi(), width) * gauss(v.theta - tm, 6.0) * (side * v.phi > -4.0) as u8 as f64
}

fn smile(head: &Head, neutral: &[Vec3], side: f64) -> Vec<Vec3> {
    local_motion(head, neutral, |v| {
        let g = corner_falloff(head, v, side, 7.0);
        let cheek = 0.3 * gauss(side * v.phi - 22.0, 7.0) * gauss(v.theta - 97.0, 5.0);
        (side * 0.55 * g, 0.6 * g + cheek, -0.25 * g + 0.1 * cheek)
    })
}

fn frown(head: &Head, neutral: &[Vec3], side: f64) -> Vec<Vec3> {
    local_motion(head, neutral, |v| {
        let g = corner_falloff(head, v, side, 7.0);
        (side * 0.15 * g, -0.55 * g, -0.05 * g)
    })
}

fn pucker(head: &Head, neutral: &[Vec3]) -> Vec<Vec3> {
    let tm = head.layout().mouth_theta;
    let pc = head.mouth_corner_phi();
    local_motion(head, neutral, |v| {
        let g = gauss(v.phi, 22.0) * gauss(v.theta - tm, 6.0);
        (-(v.phi / pc).clamp(-1.0, 1.0) * 0.8 * g, 0.0, 0.6 * g)
    })
}

fn wide(head: &Head, neutral: &[Vec3]) -> Vec<Vec3> {
    local_motion(head, neutral, |v| {
        let (l, r) = (corner_falloff(head, v, 1.0, 9.0), corner_falloff(head, v, -1.0, 9.0));
        (0.7 * (l - r), -0.05 * (l + r), -0.1 * (l + r))
    })
}

/// Slides the lid of one eye: `close` in (0, 1] moves the upper lid toward
/// the lower one (1 = shut); negative values open it wider by that many
/// degrees.
fn lid(head: &Head, neutral: &[Vec3], side: f64, close: Option<f64>, wider: f64) -> Vec<Vec3> {
    let (inner, outer) = head.eye_corner_phis(side);
    let (lo, hi) = (inner.min(outer), inner.max(outer));
    head.vertices
        .iter()
        .zip(neutral)
        .map(|(v, p)| {
            if v.kind != Kind::Skin {
                return *p;
            }
            let lat = smoothstep(lo - 4.0, lo, v.phi) * (1.0 - smoothstep(hi, hi + 4.0, v.phi));
            if lat == 0.0 {
                return *p;
            }
            let (u, l) = head.eye_arcs(side, v.phi);
            let new_u = match close {
                Some(c) => u + c * 0.94 * (l - u),
                None => u - wider,
            };
            let theta = v.theta;
            let moved = if theta <= u {
                theta + (new_u - u) * smoothstep(u - 7.0, u, theta)
            } else if theta < l {
                new_u + (theta - u) / (l - u) * (l - new_u)
            } else {
                theta
            };
            let t = theta + lat * (moved - theta);
            if (t - theta).abs() < 1e-12 {
                return *p;
            }
            *p + head.surface(v.phi, t) - head.surface(v.phi, theta)
        })
        .collect()
}

fn brow(head: &Head, neutral: &[Vec3], side: f64, up: bool) -> Vec<Vec3> {
    local_motion(head, neutral, |v| {
        if !matches!(v.kind, Kind::Skin) {
            return (0.0, 0.0, 0.0);
        }
        let sp = side * v.phi;
        let g = gauss(sp - 18.0, 11.0) * gauss(v.theta - 69.0, 7.0) * (sp > -3.0) as u8 as f64;
        if up { (0.0, 0.75 * g, 0.05 * g) } else { (-side * 0.2 * g * gauss(sp - 10.0, 8.0), -0.6 * g, -0.05 * g) }
    })
}

/// Every shape as `(name, full target positions)`.
pub(crate) fn all(head: &Head) -> Vec<(&'static str, Vec<Vec3>)> {
    let n = head.neutral_positions();
    vec![
        ("jawOpen", jaw_open(head, &n)),
        ("mouthSmile_L", smile(head, &n, 1.0)),
        ("mouthSmile_R", smile(head, &n, -1.0)),
        ("mouthFrown_L", frown(head, &n, 1.0)),
        ("mouthFrown_R", frown(head, &n, -1.0)),
        ("mouthPucker", pucker(head, &n)),
        ("mouthWide", wide(head, &n)),
        ("eyeBlink_L", lid(head, &n, 1.0, Some(1.0), 0.0)),
        ("eyeBlink_R", lid(head, &n, -1.0, Some(1.0), 0.0)),
        ("eyeWide_L", lid(head, &n, 1.0, None, 1.7)),
        ("eyeWide_R", lid(head, &n, -1.0, None, 1.7)),
        ("browUp_L", brow(head, &n, 1.0, true)),
        ("browUp_R", brow(head, &n, -1.0, true)),
        ("browDown_L", brow(head, &n, 1.0, false)),
        ("browDown_R", brow(head, &n, -1.0, false)),
    ]
}
