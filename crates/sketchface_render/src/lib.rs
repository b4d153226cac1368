//! Software rendering (no GPU): a z-buffered rasteriser with smooth
//! shading, plus 2D overlays (strokes, landmark points), to PNG.
//!
//! Images use the camera's pixel convention (origin top-left, y down), so a
//! stroke drawn over a render in a paint program lands where the camera
//! projects it. Reference renders for artists and the job reports use it.

use std::path::Path;

use sketchface_core::mesh::vertex_normals;
use sketchface_core::{Camera, Result, Vec2, Vec3};

mod image;
pub use image::{Rgb, RgbImage};

/// How to shade a mesh.
#[derive(Clone, Debug)]
pub struct Style {
    /// Colour of surfaces facing the camera (linear-ish RGB in [0, 1]).
    pub color: [f32; 3],
    /// Colour of back faces seen through openings (the mouth's inside).
    pub inside: [f32; 3],
    /// Background.
    pub background: [u8; 3],
    /// Supersampling factor per axis (1 = none).
    pub supersample: u32,
}

impl Default for Style {
    fn default() -> Self {
        Self { color: [0.86, 0.68, 0.58], inside: [0.35, 0.08, 0.1], background: [38, 40, 46], supersample: 2 }
    }
}

/// Per-vertex colours for a rig: `style.color` everywhere, `style.inside`
/// on its `mouth_bag` group (the inside of the mouth), and the parts of a
/// stylized head in the colours a toon shader paints them, by the part's
/// name as VRoid and most exporters name them (eye white, iris, highlight,
/// eyeline, lashes, brows, the mouth's inside, hair). For the picture
/// only: nothing in the method reads a part's name. `None` when nothing
/// is coloured otherwise.
pub fn rig_colors(rig: &sketchface_core::Rig, style: &Style) -> Option<Vec<[f32; 3]>> {
    let mut c: Option<Vec<[f32; 3]>> = None;
    let mut paint = |range: std::ops::Range<usize>, colour: [f32; 3]| {
        let c = c.get_or_insert_with(|| vec![style.color; rig.vertex_count()]);
        for slot in c.get_mut(range).into_iter().flatten() {
            *slot = colour;
        }
    };
    for part in &rig.parts {
        let name = part.name.to_ascii_lowercase();
        let colour = if name.contains("white") || name.contains("highlight") {
            Some([0.95, 0.95, 0.97])
        } else if name.contains("iris") || name.contains("pupil") {
            Some([0.25, 0.32, 0.55])
        } else if ["eyeline", "lash", "brow"].iter().any(|k| name.contains(k)) {
            Some([0.2, 0.14, 0.13])
        } else if name.contains("mouth") || name.contains("teeth") || name.contains("tongue") {
            Some(style.inside)
        } else if name.contains("hair") {
            Some([0.45, 0.28, 0.2])
        } else {
            None
        };
        if let Some(colour) = colour {
            paint(part.first as usize..(part.first + part.count) as usize, colour);
        }
    }
    if let Some(bag) = rig.groups.get("mouth_bag") {
        for &v in bag {
            paint(v as usize..v as usize + 1, style.inside);
        }
    }
    c
}

/// The renderer's light: a key light from the upper left, a highlight,
/// and the display curve.
struct Lighting {
    light: Vec3,
    half: Vec3,
    curve: Vec<f32>,
}

impl Lighting {
    /// Points of the curve `x^(1/1.15)`, tabulated (a power per channel
    /// and sample was a sixth of the time).
    const CURVE: usize = 1024;

    fn new(camera: &Camera) -> Self {
        // From the camera's upper left, whichever way the camera looks
        // (a face looking toward -z is lit as one looking toward +z).
        let forward = camera.forward();
        let right = forward.cross(&camera.up).normalize();
        let up = right.cross(&forward);
        let light = (-0.35 * right + 0.45 * up - forward).normalize();
        let half = (light - camera.forward()).normalize();
        let curve = (0..=Self::CURVE).map(|i| ((i as f64 / Self::CURVE as f64).powf(1.0 / 1.15)) as f32).collect();
        Self { light, half, curve }
    }

    #[inline(always)]
    fn display(&self, x: f64) -> f32 {
        let t = x.clamp(0.0, 1.0) * Self::CURVE as f64;
        let i = (t as usize).min(Self::CURVE - 1);
        let f = (t - i as f64) as f32;
        self.curve[i] + (self.curve[i + 1] - self.curve[i]) * f
    }

    /// `base` lit with normal `n` (turned to the camera when the surface's
    /// back is seen, `front` false).
    #[inline(always)]
    fn shade(&self, base: [f32; 3], n: &Vec3, front: bool) -> [f32; 3] {
        let nn = if front { *n } else { -n };
        let diffuse = nn.dot(&self.light).max(0.0);
        let spec = nn.dot(&self.half).max(0.0).powi(40) * 0.18;
        let shade = 0.22 + 0.78 * diffuse;
        // Written out: `base.map(..)` was not inlined (a call a pixel).
        let [r, g, b] = base;
        [self.display(r as f64 * shade + spec), self.display(g as f64 * shade + spec), self.display(b as f64 * shade + spec)]
    }
}

/// The face as a GPU draws it without a depth buffer (egui's meshes):
/// every vertex in `camera`'s pixels, lit as [`render`] lights a pixel with
/// that vertex's normal (the inside colour where its back is seen), and the
/// triangles in front of the camera ordered back to front (by the mean
/// depth of their corners).
pub fn painter_triangles(
    camera: &Camera,
    positions: &[Vec3],
    triangles: &[[u32; 3]],
    colors: Option<&[[f32; 3]]>,
    style: &Style,
) -> (Vec<(Vec2, [u8; 3])>, Vec<[u32; 3]>) {
    let normals = vertex_normals(positions, triangles);
    let lighting = Lighting::new(camera);
    let fwd = camera.forward();
    let projector = camera.projector();
    let mut depth = Vec::with_capacity(positions.len());
    let vertices = positions
        .iter()
        .zip(&normals)
        .enumerate()
        .map(|(v, (p, n))| {
            let (q, d) = projector.project(p);
            depth.push(d);
            let front = -n.dot(&fwd) >= 0.0;
            let base = if front { colors.map_or(style.color, |cs| cs[v]) } else { style.inside };
            (q, lighting.shade(base, n, front).map(to_byte))
        })
        .collect::<Vec<_>>();
    let (w, h) = (camera.width as f64, camera.height as f64);
    let mut order: Vec<(f64, [u32; 3])> = triangles
        .iter()
        .filter_map(|t| {
            let [a, b, c] = t.map(|i| i as usize);
            let (da, db, dc) = (depth[a], depth[b], depth[c]);
            if da <= 0.0 || db <= 0.0 || dc <= 0.0 {
                return None;
            }
            let (pa, pb, pc) = (vertices[a].0, vertices[b].0, vertices[c].0);
            let (lo, hi) = (pa.inf(&pb).inf(&pc), pa.sup(&pb).sup(&pc));
            (hi.x >= 0.0 && hi.y >= 0.0 && lo.x <= w && lo.y <= h).then_some((da + db + dc, *t))
        })
        .collect();
    order.sort_unstable_by(|x, y| y.0.total_cmp(&x.0));
    (vertices, order.into_iter().map(|(_, t)| t).collect())
}

/// `x.floor()`, inline: on the baseline x86-64 target (no SSE4.1) `floor`
/// and `ceil` are calls into libm, a quarter of a render's time at the
/// monitor's sizes (measured, BENCHMARKS.md issue 23). Exact for every
/// value: those beyond 2^52 (and infinities, NaN) are already whole and
/// go to `floor` itself.
#[inline(always)]
fn floor(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = x as i64 as f64;
        if t > x { t - 1.0 } else { t }
    } else {
        x.floor()
    }
}

/// A colour channel in `0..=1` (clamped) as a byte, rounded half away
/// from zero: `(x.clamp(0, 1) * 255).round() as u8`, inline (`roundf` is
/// a libm call on the baseline target, three a pixel) and without a branch
/// (a tenth of a small render was the mispredicted one). Exact: an `f32`
/// below 256 plus 0.5 is exact in `f64`, so truncating it rounds half up,
/// which is half away from zero for these values; `as` takes NaN to 0.
#[inline(always)]
fn to_byte(x: f32) -> u8 {
    let v = x.clamp(0.0, 1.0) * 255.0;
    (f64::from(v) + 0.5) as u8
}

/// `x.ceil()`, inline, as [`floor`].
#[inline(always)]
fn ceil(x: f64) -> f64 {
    if x.abs() < 4_503_599_627_370_496.0 {
        let t = x as i64 as f64;
        if t < x { t + 1.0 } else { t }
    } else {
        x.ceil()
    }
}

/// Renders triangles (#T by 3 indices into `positions`) seen by `camera`.
/// `colors`, when given, holds one colour per vertex and replaces
/// `style.color`.
pub fn render(camera: &Camera, positions: &[Vec3], triangles: &[[u32; 3]], colors: Option<&[[f32; 3]]>, style: &Style) -> RgbImage {
    let ss = style.supersample.max(1);
    let (w, h) = (camera.width * ss, camera.height * ss);
    let mut cam = camera.clone();
    cam.width = w;
    cam.height = h;
    let normals = vertex_normals(positions, triangles);
    let projector = cam.projector();
    let projected: Vec<(Vec2, f64)> = positions.iter().map(|p| projector.project(p)).collect();
    // Pass 1: visibility only (depth, triangle, barycentrics), so hidden
    // fragments (the back of the head, teeth, eyeballs behind the skin)
    // cost no shading. Pass 2 shades each covered sample once.
    let n = (w * h) as usize;
    let mut depth = vec![f64::INFINITY; n];
    let mut hit = vec![u32::MAX; n];
    let mut bary = vec![[0f32; 2]; n];
    for (ti, t) in triangles.iter().enumerate() {
        let [a, b, c] = t.map(|i| i as usize);
        let (pa, da) = projected[a];
        let (pb, db) = projected[b];
        let (pc, dc) = projected[c];
        if da <= 0.0 || db <= 0.0 || dc <= 0.0 {
            continue;
        }
        let area = (pb - pa).perp(&(pc - pa));
        if !(area.abs() >= 1e-12 && area.is_finite()) {
            continue;
        }
        // Only pixels whose centre (x + 0.5, y + 0.5) lies in the
        // triangle's box can be covered: most triangles of a face seen at
        // the monitor's sizes are a pixel or two across, and many cover
        // no centre at all.
        let x0 = ceil(pa.x.min(pb.x).min(pc.x) - 0.5).max(0.0) as i64;
        let x1 = floor(pa.x.max(pb.x).max(pc.x) - 0.5).min(w as f64 - 1.0) as i64;
        let y0 = ceil(pa.y.min(pb.y).min(pc.y) - 0.5).max(0.0) as i64;
        let y1 = floor(pa.y.max(pb.y).max(pc.y) - 0.5).min(h as f64 - 1.0) as i64;
        if x0 > x1 || y0 > y1 {
            continue;
        }
        // The barycentric weights and the depth are affine in the pixel
        // centre: w(x, y) = wx x + wy y + w0.
        let inv = 1.0 / area;
        let weight = |q: Vec2| ((pb - q).perp(&(pc - q)) * inv, (pc - q).perp(&(pa - q)) * inv);
        let (a0, b0) = weight(Vec2::zeros());
        let (ax, bx) = weight(Vec2::x());
        let (ay, by) = weight(Vec2::y());
        let (ax, ay, bx, by) = (ax - a0, ay - a0, bx - b0, by - b0);
        let (cx, cy, c0) = (-ax - bx, -ay - by, 1.0 - a0 - b0);
        let narrow = x1 - x0 < 6;
        for y in y0..=y1 {
            let yc = y as f64 + 0.5;
            // w(x) = s x + t for the three weights at this row.
            let rows = [(ax, ay * yc + a0), (bx, by * yc + b0), (cx, cy * yc + c0)];
            let (mut lo, mut hi) = (x0, x1);
            if !narrow {
                // Per row, only the span where all three can be >= 0 is
                // visited (a pixel of margin each side; the exact test
                // below decides).
                let (mut l, mut r) = (x0 as f64, x1 as f64);
                for (sl, t) in rows {
                    if sl > 0.0 {
                        l = l.max(floor(-t / sl - 0.5) - 1.0);
                    } else if sl < 0.0 {
                        r = r.min(ceil(-t / sl - 0.5) + 1.0);
                    } else if t < 0.0 {
                        r = l - 1.0;
                    }
                }
                if l.is_nan() || r.is_nan() || l > r {
                    continue;
                }
                (lo, hi) = ((l as i64).max(x0), (r as i64).min(x1));
            }
            let row = (y as u32 * w) as usize;
            let [(sa, ta), (sb, tb), (sc, tc)] = rows;
            for x in lo..=hi {
                let xc = x as f64 + 0.5;
                let (wa, wb, wc) = (sa * xc + ta, sb * xc + tb, sc * xc + tc);
                if wa < 0.0 || wb < 0.0 || wc < 0.0 {
                    continue;
                }
                // Perspective-correct depth is close enough for shading.
                let d = wa * da + wb * db + wc * dc;
                let k = row + x as usize;
                if d >= depth[k] {
                    continue;
                }
                depth[k] = d;
                hit[k] = ti as u32;
                bary[k] = [wa as f32, wb as f32];
            }
        }
    }
    let fwd = cam.forward();
    let lighting = Lighting::new(&cam);
    let background = style.background.map(|b| b as f32 / 255.0);
    let shade = |k: usize| -> [f32; 3] {
        let Some(t) = triangles.get(hit[k] as usize) else { return background };
        let [a, b, c] = t.map(|i| i as usize);
        let (wa, wb) = (bary[k][0] as f64, bary[k][1] as f64);
        let wc = 1.0 - wa - wb;
        let n = (normals[a] * wa + normals[b] * wb + normals[c] * wc).normalize();
        let front = -n.dot(&fwd) >= 0.0;
        let base = if !front {
            style.inside
        } else {
            colors.map_or(style.color, |cs| {
                let (ca, cb, cc) = (cs[a], cs[b], cs[c]);
                [0, 1, 2].map(|i| (ca[i] as f64 * wa + cb[i] as f64 * wb + cc[i] as f64 * wc) as f32)
            })
        };
        lighting.shade(base, &n, front)
    };
    let mut img = RgbImage::from_pixel(camera.width, camera.height, Rgb(style.background));
    for y in 0..camera.height {
        for x in 0..camera.width {
            let mut acc = [0f32; 3];
            for sy in 0..ss {
                for sx in 0..ss {
                    let k = ((y * ss + sy) * w + x * ss + sx) as usize;
                    let c = shade(k);
                    for i in 0..3 {
                        acc[i] += c[i];
                    }
                }
            }
            let n = (ss * ss) as f32;
            img.put_pixel(x, y, Rgb(acc.map(|c| to_byte(c / n))));
        }
    }
    img
}

fn blend(img: &mut RgbImage, x: i64, y: i64, color: [u8; 3], alpha: f64) {
    if x < 0 || y < 0 || x >= img.width() as i64 || y >= img.height() as i64 || alpha <= 0.0 {
        return;
    }
    let p = img.get_pixel_mut(x as u32, y as u32);
    for (c, &target) in p.0.iter_mut().zip(&color) {
        *c = (*c as f64 * (1.0 - alpha) + target as f64 * alpha).round() as u8;
    }
}

/// The pixel columns and rows of the box `lo..hi` (pixels) that lie in the
/// picture (empty where none does).
fn clipped(img: &RgbImage, lo: Vec2, hi: Vec2) -> (std::ops::RangeInclusive<i64>, std::ops::RangeInclusive<i64>) {
    let (w, h) = (img.width() as f64, img.height() as f64);
    let range = |a: f64, b: f64, n: f64| -> std::ops::RangeInclusive<i64> {
        let (a, b) = (a.floor().max(0.0), b.ceil().min(n - 1.0));
        if a.is_nan() || b.is_nan() || a > b { std::ops::RangeInclusive::new(1, 0) } else { a as i64..=b as i64 }
    };
    (range(lo.x, hi.x, w), range(lo.y, hi.y, h))
}

/// Draws a filled disc (antialiased edge).
pub fn draw_disc(img: &mut RgbImage, centre: Vec2, radius: f64, color: [u8; 3]) {
    let r = radius + 1.0;
    let (xs, ys) = clipped(img, centre - Vec2::repeat(r), centre + Vec2::repeat(r));
    for y in ys {
        for x in xs.clone() {
            let d = (Vec2::new(x as f64 + 0.5, y as f64 + 0.5) - centre).norm();
            blend(img, x, y, color, (radius + 0.5 - d).clamp(0.0, 1.0));
        }
    }
}

/// Draws `text` with its top-left corner at `at` (pixels), `size` pixels
/// tall, in `color`, over a dark box so it reads on any background (the
/// Hack font that egui ships, rasterised with ab_glyph). Lines split at
/// `\n`.
pub fn draw_text(img: &mut RgbImage, at: Vec2, text: &str, size: f32, color: [u8; 3]) {
    use ab_glyph::{Font, FontRef, ScaleFont};
    let Ok(font) = FontRef::try_from_slice(epaint_default_fonts::HACK_REGULAR) else { return };
    let scaled = font.as_scaled(size);
    let line_h = scaled.height() + scaled.line_gap();
    let width = |line: &str| line.chars().map(|c| scaled.h_advance(font.glyph_id(c))).sum::<f32>();
    let lines: Vec<&str> = text.lines().collect();
    let box_w = lines.iter().map(|l| width(l)).fold(0.0f32, f32::max) + 6.0;
    let box_h = line_h * lines.len() as f32 + 4.0;
    let (x0, y0) = (at.x as f32, at.y as f32);
    for y in (y0.max(0.0) as u32)..((y0 + box_h).max(0.0) as u32).min(img.height()) {
        for x in (x0.max(0.0) as u32)..((x0 + box_w).max(0.0) as u32).min(img.width()) {
            let p = img.get_pixel_mut(x, y);
            p.0 = p.0.map(|c| (c as f32 * 0.35) as u8);
        }
    }
    for (k, line) in lines.iter().enumerate() {
        let mut caret = x0 + 3.0;
        let baseline = y0 + 2.0 + scaled.ascent() + k as f32 * line_h;
        for c in line.chars() {
            let id = font.glyph_id(c);
            let glyph = id.with_scale_and_position(size, ab_glyph::point(caret, baseline));
            caret += scaled.h_advance(id);
            let Some(outline) = font.outline_glyph(glyph) else { continue };
            let b = outline.px_bounds();
            outline.draw(|gx, gy, cov| {
                let (x, y) = (b.min.x as i64 + gx as i64, b.min.y as i64 + gy as i64);
                if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
                    let p = img.get_pixel_mut(x as u32, y as u32);
                    for (c, &target) in p.0.iter_mut().zip(&color) {
                        *c = (*c as f32 * (1.0 - cov) + target as f32 * cov) as u8;
                    }
                }
            });
        }
    }
}

/// Draws a polyline of the given width (antialiased).
pub fn draw_polyline(img: &mut RgbImage, points: &[Vec2], closed: bool, width: f64, color: [u8; 3]) {
    let n = points.len();
    if n == 0 {
        return;
    }
    let segments = if closed { n } else { n - 1 };
    let r = 0.5 * width;
    for s in 0..segments {
        let (a, b) = (points[s], points[(s + 1) % n]);
        let lo = a.inf(&b) - Vec2::repeat(r + 1.0);
        let hi = a.sup(&b) + Vec2::repeat(r + 1.0);
        let ab = b - a;
        let len2 = ab.norm_squared().max(1e-12);
        // Only the pixels of the picture: a segment to a point far off it
        // is walked where it can be seen.
        let (xs, ys) = clipped(img, lo, hi);
        for y in ys {
            for x in xs.clone() {
                let p = Vec2::new(x as f64 + 0.5, y as f64 + 0.5);
                let t = ((p - a).dot(&ab) / len2).clamp(0.0, 1.0);
                let d = (p - (a + ab * t)).norm();
                let alpha = (r + 0.5 - d).clamp(0.0, 1.0);
                if alpha > 0.0 {
                    // Max-blend so overlapping segments do not darken.
                    let px = img.get_pixel(x.clamp(0, img.width() as i64 - 1) as u32, y.clamp(0, img.height() as i64 - 1) as u32).0;
                    let close = px.iter().zip(color.iter()).all(|(a, b)| a.abs_diff(*b) < 3);
                    if !close {
                        blend(img, x, y, color, alpha);
                    }
                }
            }
        }
    }
}

/// Encodes an image as PNG bytes.
///
/// # Errors
/// [`sketchface_core::Error::Invalid`] if encoding fails.
pub fn png_bytes(img: &RgbImage) -> Result<Vec<u8>> {
    img.png_bytes()
}

/// Writes an image as PNG, atomically.
///
/// # Errors
/// [`sketchface_core::Error::Io`] if the file cannot be written.
pub fn save_png(img: &RgbImage, path: &Path) -> Result<()> {
    sketchface_core::atomic::write_bytes_atomic(path, &png_bytes(img)?)
}

#[cfg(test)]
mod tests {

    #[test]
    fn inline_floor_ceil_and_rounding_equal_the_standard_ones() {
        let mut xs =
            vec![0.0, -0.0, 0.5, -0.5, 1.0, -1.0, 2.5, -2.5, 1e-300, -1e-300, 4.5e15, -4.5e15, 4.503599627370497e15, 1e300, -1e300];
        xs.extend([f64::INFINITY, f64::NEG_INFINITY, f64::MAX, f64::MIN, 0.49999999999999994, -0.49999999999999994]);
        let mut v = 0.37f64;
        for _ in 0..10_000 {
            v = (v * 7919.0 + 0.123).fract();
            xs.push((v - 0.5) * 4096.0);
        }
        for x in xs {
            assert_eq!(floor(x), x.floor(), "{x}");
            assert_eq!(ceil(x), x.ceil(), "{x}");
        }
        assert!(floor(f64::NAN).is_nan() && ceil(f64::NAN).is_nan());
        let mut c = -0.25f32;
        while c < 1.25 {
            for x in [c, f32::from_bits(c.to_bits() + 1), f32::from_bits(c.to_bits().saturating_sub(1))] {
                assert_eq!(to_byte(x), (x.clamp(0.0, 1.0) * 255.0).round() as u8, "{x}");
            }
            c += 1.0 / 4096.0;
        }
        for k in 0..=255u32 {
            let half = (k as f32 + 0.5) / 255.0;
            assert_eq!(to_byte(half), (half.clamp(0.0, 1.0) * 255.0).round() as u8, "{half}");
        }
        assert_eq!(to_byte(f32::NAN), f32::NAN.clamp(0.0, 1.0) as u8);
    }

    #[test]
    fn text_is_drawn_inside_its_box() {
        let mut img = RgbImage::from_pixel(200, 60, Rgb([0, 0, 0]));
        draw_text(&mut img, Vec2::new(10.0, 10.0), "mouth 1.0 px²\nface", 14.0, [255, 255, 255]);
        let lit: Vec<(u32, u32)> = img.enumerate_pixels().filter(|(_, _, p)| p.0[0] > 128).map(|(x, y, _)| (x, y)).collect();
        assert!(lit.len() > 80, "{} pixels lit", lit.len());
        assert!(lit.iter().all(|&(x, y)| x >= 10 && (10..10 + 2 * 18 + 4).contains(&y)), "ink outside the text's box");
        // Two lines: ink in both.
        assert!(lit.iter().any(|&(_, y)| y < 26) && lit.iter().any(|&(_, y)| y > 28));
    }

    use super::*;
    use sketchface_core::Projection;

    #[test]
    fn a_line_to_a_point_far_off_the_picture_is_drawn_where_it_is_seen_and_fast() {
        // 402,650 px away (the fuzzed SVG of issue 37): walking the
        // segment's box would take hours; clipped, it is the picture.
        let mut img = RgbImage::new(64, 64);
        let far = Vec2::new(6442949672953.62, 30.0);
        draw_polyline(&mut img, &[Vec2::new(10.0, 30.0), far], false, 2.0, [255, 0, 0]);
        draw_disc(&mut img, far, 5.0, [0, 255, 0]);
        // The visible part of the line is drawn, right to the edge.
        assert_eq!(img.get_pixel(63, 30).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(12, 30).0, [255, 0, 0]);
        assert_eq!(img.get_pixel(5, 30).0, [0, 0, 0]);
        assert!(img.pixels().iter().all(|p| p.0[1] == 0), "the far disc drew on the picture");
    }

    #[test]
    fn a_square_facing_the_camera_covers_its_projection_and_nothing_else() {
        let cam =
            Camera::look_at(Vec3::new(0.0, 0.0, 10.0), Vec3::zeros(), Vec3::y(), Projection::Orthographic { height: 4.0 }, 40, 40).unwrap();
        let p = vec![Vec3::new(-1.0, -1.0, 0.0), Vec3::new(1.0, -1.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(-1.0, 1.0, 0.0)];
        let style = Style { supersample: 1, ..Style::default() };
        let img = render(&cam, &p, &[[0, 1, 2], [0, 2, 3]], None, &style);
        let bg = Rgb(style.background);
        // The square spans pixels 10..30 on both axes (4 world units over 40 px).
        assert_ne!(*img.get_pixel(20, 20), bg);
        assert_ne!(*img.get_pixel(10, 29), bg);
        assert_eq!(*img.get_pixel(9, 20), bg);
        assert_eq!(*img.get_pixel(20, 30), bg);
        let lit = img.get_pixel(20, 20).0;
        assert!(lit[0] > lit[2], "skin colour is warm: {lit:?}");
    }

    #[test]
    fn small_and_large_triangles_cover_exactly_the_pixel_centres_inside_them() {
        // One pixel per world unit: (X, Y, 0) lands on pixel (20 + X, 20 - Y).
        let cam = Camera::look_at(Vec3::new(0.0, 0.0, 10.0), Vec3::zeros(), Vec3::y(), Projection::Orthographic { height: 40.0 }, 40, 40)
            .unwrap();
        let style = Style { supersample: 1, ..Style::default() };
        let bg = Rgb(style.background);
        let mut seed = 0x2545f491u64;
        let mut next = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut covered_total = 0;
        for k in 0..400 {
            // Sizes from a fraction of a pixel to most of the image.
            let size = [0.6, 1.5, 4.0, 30.0][k % 4];
            let c = Vec2::new(next() * 30.0 + 5.0, next() * 30.0 + 5.0);
            let px: Vec<Vec2> = (0..3).map(|_| c + Vec2::new(next() - 0.5, next() - 0.5) * size).collect();
            let p: Vec<Vec3> = px.iter().map(|q| Vec3::new(q.x - 20.0, 20.0 - q.y, 0.0)).collect();
            let img = render(&cam, &p, &[[0, 1, 2]], None, &style);
            let area = (px[1] - px[0]).perp(&(px[2] - px[0]));
            for y in 0..40u32 {
                for x in 0..40u32 {
                    let q = Vec2::new(x as f64 + 0.5, y as f64 + 0.5);
                    let e = [0, 1, 2].map(|i| (px[(i + 1) % 3] - q).perp(&(px[(i + 2) % 3] - q)) / area);
                    // Centres on an edge (to rounding) may go either way.
                    if e.iter().any(|w| w.abs() < 1e-9) {
                        continue;
                    }
                    let inside = e.iter().all(|&w| w > 0.0);
                    covered_total += usize::from(inside);
                    assert_eq!(*img.get_pixel(x, y) != bg, inside, "triangle {k} {px:?}, pixel ({x}, {y})");
                }
            }
        }
        assert!(covered_total > 3_000, "{covered_total} pixels covered in all");
    }

    #[test]
    fn painter_triangles_come_back_to_front_lit_as_the_software_render() {
        let cam =
            Camera::look_at(Vec3::new(0.0, 0.0, 10.0), Vec3::zeros(), Vec3::y(), Projection::Orthographic { height: 4.0 }, 40, 40).unwrap();
        // A near square (z = 1) over a far one (z = -1), and a triangle
        // behind the camera (dropped).
        let mut p = Vec::new();
        for z in [1.0, -1.0] {
            p.extend([Vec3::new(-1.0, -1.0, z), Vec3::new(1.0, -1.0, z), Vec3::new(1.0, 1.0, z), Vec3::new(-1.0, 1.0, z)]);
        }
        p.extend([Vec3::new(0.0, 0.0, 20.0), Vec3::new(1.0, 0.0, 20.0), Vec3::new(0.0, 1.0, 20.0)]);
        let tris = [[0, 1, 2], [0, 2, 3], [4, 5, 6], [4, 6, 7], [8, 9, 10]];
        let style = Style { supersample: 1, ..Style::default() };
        let (vertices, order) = painter_triangles(&cam, &p, &tris, None, &style);
        assert_eq!(vertices.len(), p.len());
        assert_eq!(vertices[4].0, cam.project(&p[4]).0);
        // The far square's two triangles first, the near one's drawn over
        // them; the one behind the camera dropped.
        assert_eq!(order.len(), 4);
        assert!(order[..2].iter().all(|t| t.iter().all(|&v| (4..8).contains(&v))));
        assert!(order[2..].iter().all(|t| t.iter().all(|&v| v < 4)));
        // A flat square facing the camera is lit evenly, as the software
        // renderer lights its pixels.
        let img = render(&cam, &p[..4], &[[0, 1, 2], [0, 2, 3]], None, &style);
        let soft = img.get_pixel(20, 20).0;
        for (_, c) in &vertices[..4] {
            assert!(c.iter().zip(soft).all(|(a, b)| (*a as i32 - b as i32).abs() <= 1), "{c:?} against {soft:?}");
        }
    }
}
