//! Layout and sculpting of the built-in head.
//!
//! The head is a grid in angles: column `s` (signed, `-C/2 < s <= C/2`, 0 at
//! the front) has longitude `phi`, row `j` (0 = top pole, `ROWS` = bottom
//! pole) has polar angle `theta` from +y. Columns and rows are denser on the
//! face. Around each eye and the mouth the rows are bent (per column, a
//! monotone piecewise-linear map of the rows, so nothing folds) so that two
//! rows meet the feature's corners: the lid openings and the lip outline are
//! then edge loops of the mesh. Geometry is a head-shaped ellipsoid plus a
//! displacement along the normal, a sum of smooth feature terms evaluated
//! at the bent angles; the feature lines (lid edges, lip borders) are where
//! those terms have their creases, so the loops lie on them.

use std::f64::consts::PI;

use sketchface_core::Vec3;

/// Columns around the head.
pub(crate) const COLUMNS: i32 = 112;
/// Rows from pole to pole (`ROWS - 1` rings).
pub(crate) const ROWS: usize = 72;
/// Rings of the mouth bag between the lips and its closing point.
const BAG_RINGS: usize = 4;

pub(crate) fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

pub(crate) fn gauss(x: f64, sigma: f64) -> f64 {
    (-(x / sigma).powi(2)).exp()
}

fn lerp(a: f64, b: f64, t: f64) -> f64 {
    a + (b - a) * t
}

/// Longitude (radians) of signed column `s`: dense at the front.
fn column_phi(s: i32) -> f64 {
    let t = 2.0 * s as f64 / COLUMNS as f64;
    PI * (0.28 * t + 0.72 * t.powi(3))
}

/// Polar angle (radians) of row `j`: dense around the face.
fn row_theta(j: usize) -> f64 {
    let s = 2.0 * j as f64 / ROWS as f64 - 1.0;
    0.5 * PI + 0.5 * PI * (0.42 * s + 0.58 * s.powi(3))
}

fn nearest_row(theta_deg: f64) -> usize {
    (1..ROWS)
        .min_by(|&a, &b| {
            let da = (row_theta(a).to_degrees() - theta_deg).abs();
            let db = (row_theta(b).to_degrees() - theta_deg).abs();
            da.total_cmp(&db)
        })
        .unwrap_or(ROWS / 2)
}

fn nearest_column(phi_deg: f64) -> i32 {
    (0..COLUMNS / 2)
        .min_by(|&a, &b| {
            let da = (column_phi(a).to_degrees() - phi_deg).abs();
            let db = (column_phi(b).to_degrees() - phi_deg).abs();
            da.total_cmp(&db)
        })
        .unwrap_or(0)
}

/// A lens: two rows (`rows` above and below the centre row) that meet near
/// the corner columns `s0 < s1` (both on the positive side for an eye; the
/// mouth is centred). Angles in degrees.
#[derive(Clone, Debug)]
struct Lens {
    centre_row: usize,
    rows: usize,
    /// Rows over which the bend fades back to the natural grid.
    blend: usize,
    phi0: f64,
    phi1: f64,
    /// Angular half-openings above and below the centre row.
    up: f64,
    down: f64,
    /// Degrees over which the bend fades beyond the corners.
    fade: f64,
    /// Shape of the upper and lower arcs, `t` in [0, 1] from `phi0` to `phi1`.
    upper: fn(f64) -> f64,
    lower: fn(f64) -> f64,
}

/// Smallest opening at the corners, as a fraction (keeps quads non-degenerate).
const CORNER_OPENING: f64 = 0.12;

impl Lens {
    fn centre(&self) -> f64 {
        row_theta(self.centre_row).to_degrees()
    }

    /// Upper and lower arc angles (degrees) at longitude `phi` (degrees).
    fn arcs(&self, phi: f64) -> (f64, f64) {
        let c = self.centre();
        let nat_up = row_theta(self.centre_row - self.rows).to_degrees();
        let nat_down = row_theta(self.centre_row + self.rows).to_degrees();
        let t = (phi - self.phi0) / (self.phi1 - self.phi0);
        let open = |f: fn(f64) -> f64, t: f64| f(t.clamp(0.0, 1.0)).max(CORNER_OPENING);
        if (0.0..=1.0).contains(&t) {
            (c - self.up * open(self.upper, t), c + self.down * open(self.lower, t))
        } else {
            let dist = if t < 0.0 { self.phi0 - phi } else { phi - self.phi1 };
            let k = smoothstep(0.0, self.fade, dist);
            (lerp(c - self.up * CORNER_OPENING, nat_up, k), lerp(c + self.down * CORNER_OPENING, nat_down, k))
        }
    }

    /// Offsets (degrees) this lens adds to rows at longitude `phi`.
    fn offsets(&self, phi: f64, out: &mut [f64]) {
        let (u, l) = self.arcs(phi);
        let j0 = self.centre_row;
        let off_up = u - row_theta(j0 - self.rows).to_degrees();
        let off_down = l - row_theta(j0 + self.rows).to_degrees();
        let knots = [
            (j0 - self.rows - self.blend, 0.0),
            (j0 - self.rows, off_up),
            (j0, 0.0),
            (j0 + self.rows, off_down),
            (j0 + self.rows + self.blend, 0.0),
        ];
        for w in knots.windows(2) {
            let ((ja, oa), (jb, ob)) = (w[0], w[1]);
            for (j, o) in out.iter_mut().enumerate().take(jb).skip(ja) {
                *o += lerp(oa, ob, (j - ja) as f64 / (jb - ja) as f64);
            }
        }
    }

    /// Where `(phi, theta)` lies relative to the lens: `Some((t, v))` inside
    /// its columns, `t` across in [0, 1], `v` in [-1, 1] from the upper arc
    /// to the lower one (outside the arcs `|v| > 1`).
    fn local(&self, phi: f64, theta: f64) -> Option<(f64, f64)> {
        let t = (phi - self.phi0) / (self.phi1 - self.phi0);
        if !(0.0..=1.0).contains(&t) {
            return None;
        }
        let (u, l) = self.arcs(phi);
        let c = self.centre();
        let v = if theta < c { (theta - c) / (c - u) } else { (theta - c) / (l - c) };
        Some((t, v))
    }
}

fn eye_upper(t: f64) -> f64 {
    (PI * t.powf(0.8)).sin().powf(0.75)
}
fn eye_lower(t: f64) -> f64 {
    (PI * t.powf(1.2)).sin().powf(0.9)
}
fn lip_upper(t: f64) -> f64 {
    // Two peaks of the cupid's bow with a dip at the philtrum.
    (PI * t).sin().powf(0.6) - 0.22 * gauss(t - 0.5, 0.07)
}
fn lip_lower(t: f64) -> f64 {
    (PI * t).sin().powf(0.8)
}

/// What a vertex is, for sculpting and for the shapes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum Kind {
    /// On the skin grid (poles included).
    Skin,
    /// Upper-lip copy of a vertex on the mouth line.
    LipUpper,
    /// Lower-lip copy of a vertex on the mouth line.
    LipLower,
    /// Mouth bag, ring `ring` (1-based), `u` = +1 upper half, -1 lower, 0 corner.
    Bag { ring: usize, u: f64 },
}

/// One generated vertex.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Vertex {
    /// Longitude and polar angle, degrees (bag vertices: those of the lip
    /// point they hang from).
    pub phi: f64,
    pub theta: f64,
    pub kind: Kind,
}

/// The generated head: vertices, faces and feature indices.
pub(crate) struct Head {
    pub vertices: Vec<Vertex>,
    faces: Vec<Vec<u32>>,
    /// Skin vertex of (row, signed column); rows 1..ROWS-1. Mouth-line
    /// columns hold the upper copy.
    grid: Vec<Vec<u32>>,
    lower_copy: std::collections::HashMap<i32, u32>,
    eyes: [Lens; 2],
    mouth: Lens,
    brow_row: usize,
    brow_cols: (i32, i32),
    mouth_corner: i32,
    eye_cols: (i32, i32),
    bag: Vec<u32>,
}

/// Feature placement in degrees, for docs and tests.
#[derive(Clone, Copy, Debug)]
pub struct HeadLayout {
    pub eye_centre_theta: f64,
    pub mouth_theta: f64,
    pub mouth_corner_phi: f64,
}

fn col_index(s: i32) -> usize {
    s.rem_euclid(COLUMNS) as usize
}

impl Head {
    pub fn new() -> Self {
        let eye_row = nearest_row(78.0);
        let (e_in, e_out) = (nearest_column(9.5), nearest_column(26.0));
        let eye = |side: f64| {
            let (a, b) = (side * column_phi(e_in).to_degrees(), side * column_phi(e_out).to_degrees());
            let (phi0, phi1, upper, lower): (f64, f64, fn(f64) -> f64, fn(f64) -> f64) =
                if side > 0.0 { (a, b, eye_upper, eye_lower) } else { (b, a, |t| eye_upper(1.0 - t), |t| eye_lower(1.0 - t)) };
            Lens { centre_row: eye_row, rows: 2, blend: 4, phi0, phi1, up: 3.3, down: 2.3, fade: 5.0, upper, lower }
        };
        let mouth_row = nearest_row(110.0);
        let corner = nearest_column(16.0);
        let cphi = column_phi(corner).to_degrees();
        let mouth = Lens {
            centre_row: mouth_row,
            rows: 3,
            blend: 4,
            phi0: -cphi,
            phi1: cphi,
            up: 3.3,
            down: 3.9,
            fade: 7.0,
            upper: lip_upper,
            lower: lip_lower,
        };
        let brow_row = nearest_row(67.0);
        let brow_cols = (nearest_column(7.0), nearest_column(30.0));
        let mut head = Head {
            vertices: Vec::new(),
            faces: Vec::new(),
            grid: Vec::new(),
            lower_copy: Default::default(),
            eyes: [eye(1.0), eye(-1.0)],
            mouth,
            brow_row,
            brow_cols,
            mouth_corner: corner,
            eye_cols: (e_in, e_out),
            bag: Vec::new(),
        };
        head.build();
        head
    }

    /// Bent polar angles (degrees) of all rows at signed column `s`.
    fn column_thetas(&self, s: i32) -> Vec<f64> {
        let phi = column_phi(s).to_degrees();
        let mut off = vec![0.0; ROWS + 1];
        for lens in self.eyes.iter().chain(std::iter::once(&self.mouth)) {
            lens.offsets(phi, &mut off);
        }
        // Brows: lift the brow row into an arch, fading over 3 rows.
        let (b0, b1) = (column_phi(self.brow_cols.0).to_degrees(), column_phi(self.brow_cols.1).to_degrees());
        let t = ((phi.abs() - b0) / (b1 - b0)).clamp(0.0, 1.0);
        let inside = smoothstep(b0 - 4.0, b0, phi.abs()) * (1.0 - smoothstep(b1, b1 + 4.0, phi.abs()));
        let arch = inside * (-1.6 * (PI * t).sin().powf(0.8) + 0.8 * t);
        for k in 0..=3usize {
            let w = 1.0 - k as f64 / 3.0;
            off[self.brow_row - k] += arch * w;
            if k > 0 {
                off[self.brow_row + k] += arch * w;
            }
        }
        (0..=ROWS).map(|j| row_theta(j).to_degrees() + off[j]).collect()
    }

    fn push(&mut self, phi: f64, theta: f64, kind: Kind) -> u32 {
        self.vertices.push(Vertex { phi, theta, kind });
        self.vertices.len() as u32 - 1
    }

    fn build(&mut self) {
        let half = COLUMNS / 2;
        let columns: Vec<i32> = (-half + 1..=half).collect();
        let thetas: Vec<Vec<f64>> = columns.iter().map(|&s| self.column_thetas(s)).collect();
        let top = self.push(0.0, 0.0, Kind::Skin);
        self.grid = vec![vec![u32::MAX; COLUMNS as usize]; ROWS + 1];
        // Rows in order, each across the columns (the grid's vertex order).
        #[allow(clippy::needless_range_loop)]
        for j in 1..ROWS {
            for (ci, &s) in columns.iter().enumerate() {
                let v = self.push(column_phi(s).to_degrees(), thetas[ci][j], Kind::Skin);
                self.grid[j][col_index(s)] = v;
            }
        }
        let bottom = self.push(0.0, 180.0, Kind::Skin);
        // Split the mouth line between the corners.
        let jm = self.mouth.centre_row;
        let c = self.mouth_corner;
        for s in -c + 1..c {
            let upper = self.grid[jm][col_index(s)];
            self.vertices[upper as usize].kind = Kind::LipUpper;
            let Vertex { phi, theta, .. } = self.vertices[upper as usize];
            let lower = self.push(phi, theta, Kind::LipLower);
            self.lower_copy.insert(s, lower);
        }
        // Skin faces.
        let at = |h: &Head, j: usize, s: i32, below: bool| -> u32 {
            if j == jm
                && below
                && let Some(&l) = h.lower_copy.get(&s)
            {
                return l;
            }
            h.grid[j][col_index(s)]
        };
        for &s in &columns {
            let s1 = if s == half { -half + 1 } else { s + 1 };
            self.faces.push(vec![top, self.grid[1][col_index(s)], self.grid[1][col_index(s1)]]);
            for j in 1..ROWS - 1 {
                // The quad between rows j and j+1 lies below row j.
                let q = vec![at(self, j, s, true), at(self, j + 1, s, false), at(self, j + 1, s1, false), at(self, j, s1, true)];
                self.faces.push(q);
            }
            self.faces.push(vec![bottom, self.grid[ROWS - 1][col_index(s1)], self.grid[ROWS - 1][col_index(s)]]);
        }
        self.build_bag();
    }

    /// The mouth bag: rings hanging inward from the lip opening, closed by a
    /// fan. Its boundary is traversed opposite to the skin's.
    fn build_bag(&mut self) {
        let jm = self.mouth.centre_row;
        let c = self.mouth_corner;
        let mut boundary = vec![self.grid[jm][col_index(-c)]];
        boundary.extend((-c + 1..c).map(|s| self.lower_copy[&s]));
        boundary.push(self.grid[jm][col_index(c)]);
        boundary.extend((-c + 1..c).rev().map(|s| self.grid[jm][col_index(s)]));
        let mut prev = boundary.clone();
        for ring in 1..=BAG_RINGS {
            let mut cur = Vec::with_capacity(prev.len());
            for &b in &boundary {
                let v = self.vertices[b as usize];
                let u = match v.kind {
                    Kind::LipUpper => 1.0,
                    Kind::LipLower => -1.0,
                    _ => 0.0,
                };
                let idx = self.push(v.phi, v.theta, Kind::Bag { ring, u });
                self.bag.push(idx);
                cur.push(idx);
            }
            let m = cur.len();
            for q in 0..m {
                let q1 = (q + 1) % m;
                self.faces.push(vec![prev[q1], cur[q1], cur[q], prev[q]]);
            }
            prev = cur;
        }
        let centre = self.push(0.0, self.mouth.centre(), Kind::Bag { ring: BAG_RINGS + 1, u: 0.0 });
        self.bag.push(centre);
        let m = prev.len();
        for q in 0..m {
            self.faces.push(vec![centre, prev[q], prev[(q + 1) % m]]);
        }
    }

    pub fn vertex_count(&self) -> usize {
        self.vertices.len()
    }

    pub fn face_sizes(&self) -> Vec<u32> {
        self.faces.iter().map(|f| f.len() as u32).collect()
    }

    pub fn face_indices(&self) -> Vec<u32> {
        self.faces.iter().flatten().copied().collect()
    }

    pub fn layout(&self) -> HeadLayout {
        HeadLayout {
            eye_centre_theta: self.eyes[0].centre(),
            mouth_theta: self.mouth.centre(),
            mouth_corner_phi: column_phi(self.mouth_corner).to_degrees(),
        }
    }

    // ----- geometry -------------------------------------------------------

    /// The head-shaped ellipsoid at angles in degrees.
    pub fn base(&self, phi: f64, theta: f64) -> Vec3 {
        let (p, t) = (phi.to_radians(), theta.to_radians());
        let taper = 1.0 - 0.24 * smoothstep(95.0, 165.0, theta);
        let flat = 1.0 - 0.1 * smoothstep(105.0, 170.0, theta);
        Vec3::new(7.4 * t.sin() * p.sin() * taper, 11.0 * t.cos(), 9.2 * t.sin() * p.cos() * flat)
    }

    /// Outward unit normal of the ellipsoid (finite differences; the radial
    /// direction at the poles).
    pub fn base_normal(&self, phi: f64, theta: f64) -> Vec3 {
        let h = 0.05;
        let dphi = self.base(phi + h, theta) - self.base(phi - h, theta);
        let dtheta = self.base(phi, theta + h) - self.base(phi, theta - h);
        let n = dtheta.cross(&dphi);
        if n.norm() > 1e-12 { n.normalize() } else { self.base(phi, theta).normalize() }
    }

    /// Displacement along the normal (cm): the sum of the feature terms.
    pub fn displacement(&self, phi: f64, theta: f64) -> f64 {
        let (pd, td) = (phi, theta);
        let mut d = 0.0;
        // Nose: a ridge from the bridge to the tip, wings at the nostrils.
        let along = smoothstep(79.0, 92.0, td) * (1.0 - smoothstep(96.5, 101.5, td));
        let height = 0.45 + 1.75 * smoothstep(82.0, 97.0, td);
        let width = 2.0 + 2.6 * smoothstep(86.0, 99.0, td);
        d += height * along * gauss(pd, width);
        for s in [-1.0, 1.0] {
            d += 0.4 * gauss(pd - s * 5.2, 2.4) * gauss(td - 98.5, 2.0);
        }
        // Philtrum: a shallow groove between nose and upper lip.
        d += 0.12 * gauss(pd, 4.0) * gauss(td - 104.5, 2.5) - 0.06 * gauss(pd, 1.2) * gauss(td - 104.5, 2.5);
        for (k, s) in [1.0, -1.0].into_iter().enumerate() {
            let sp = s * pd;
            // Eye socket and brow ridge.
            d -= 0.7 * gauss(sp - 17.0, 9.0) * gauss(td - 79.0, 6.0);
            d += 0.55 * gauss(td - 69.5, 3.5) * smoothstep(3.0, 9.0, sp) * (1.0 - smoothstep(28.0, 36.0, sp));
            d += self.eye_term(&self.eyes[k], pd, td);
            // Cheeks.
            d += 0.55 * gauss(sp - 24.0, 8.0) * gauss(td - 96.0, 7.0);
            // Mouth corners sink a little.
            d -= 0.12 * gauss(sp - self.mouth.phi1, 2.5) * gauss(td - self.mouth.centre(), 2.5);
        }
        // Muzzle, lips, chin.
        d += 0.6 * gauss(pd, 17.0) * gauss(td - 110.0, 8.0);
        d += self.lip_term(pd, td);
        d += 0.55 * gauss(pd, 9.0) * gauss(td - 125.0, 5.0);
        d
    }

    /// Lids and eyeball of one eye: a rim around the opening, the eyeball
    /// recessed inside it (the step is the lid edge, where the loop runs).
    fn eye_term(&self, lens: &Lens, phi: f64, theta: f64) -> f64 {
        let rim = 0.16;
        match lens.local(phi, theta) {
            Some((t, v)) if v.abs() < 1.0 - 1e-9 => {
                let open = (lens.upper)(t).max((lens.lower)(t)).max(0.0);
                rim - 0.07 + 0.06 * (1.0 - v * v) * open.sqrt()
            }
            Some((_, v)) => {
                let (u, l) = lens.arcs(phi);
                let dist = if v < 0.0 { u - theta } else { theta - l };
                rim * gauss(dist.max(0.0), 2.4)
            }
            None => {
                let (corner_phi, c) =
                    if (phi - lens.phi0).abs() < (phi - lens.phi1).abs() { (lens.phi0, lens.centre()) } else { (lens.phi1, lens.centre()) };
                let dist = ((phi - corner_phi).powi(2) + (theta - c).powi(2)).sqrt();
                rim * gauss(dist, 2.4)
            }
        }
    }

    /// Lips: full inside the outline, creased at the border, thinning to the
    /// corners.
    fn lip_term(&self, phi: f64, theta: f64) -> f64 {
        let lens = &self.mouth;
        let Some((t, v)) = lens.local(phi, theta) else { return 0.0 };
        let q = (PI * t).sin().max(0.0).sqrt();
        let amp = if v < 0.0 { 0.42 } else { 0.5 } * q;
        let a = v.abs();
        if a <= 1.0 {
            amp * (0.55 + 0.45 * (PI * a).sin())
        } else {
            let (u, l) = lens.arcs(phi);
            let dist = if v < 0.0 { u - theta } else { theta - l };
            amp * 0.55 * gauss(dist, 2.6)
        }
    }

    /// The skin surface point at angles (degrees).
    pub fn surface(&self, phi: f64, theta: f64) -> Vec3 {
        self.base(phi, theta) + self.base_normal(phi, theta) * self.displacement(phi, theta)
    }

    /// Half the resting gap between the lips (degrees of theta), 0 at the corners.
    pub fn lip_gap(&self, phi: f64) -> f64 {
        let t = ((phi - self.mouth.phi0) / (self.mouth.phi1 - self.mouth.phi0)).clamp(0.0, 1.0);
        0.12 * (PI * t).sin()
    }

    /// Position of vertex `v` of the neutral head.
    pub fn neutral_position(&self, v: &Vertex) -> Vec3 {
        match v.kind {
            Kind::Skin => self.surface(v.phi, v.theta),
            Kind::LipUpper => self.surface(v.phi, v.theta - self.lip_gap(v.phi)),
            Kind::LipLower => self.surface(v.phi, v.theta + self.lip_gap(v.phi)),
            Kind::Bag { ring, u } => self.bag_position(v.phi, v.theta, ring, u, 0.0),
        }
    }

    /// A mouth-bag point: hanging from the lip point at `(phi, theta)`,
    /// `open` in [0, 1] widens it vertically (the jaw).
    pub fn bag_position(&self, phi: f64, theta: f64, ring: usize, u: f64, open: f64) -> Vec3 {
        let centre = self.surface(0.0, self.mouth.centre());
        if ring > BAG_RINGS {
            return centre - Vec3::z() * 3.0;
        }
        let lip = self.surface(phi, theta);
        let t = ((phi - self.mouth.phi0) / (self.mouth.phi1 - self.mouth.phi0)).clamp(0.0, 1.0);
        let bulge = (PI * t).sin().max(0.0).powf(0.6);
        let k = ring - 1;
        let sx = [0.92, 0.8, 0.62, 0.38][k];
        let h = [0.25, 0.6, 0.75, 0.55][k] * (1.0 + open);
        let depth = [0.35, 0.9, 1.6, 2.3][k];
        Vec3::new(lip.x * sx, centre.y + u * h * bulge + 0.5 * (lip.y - centre.y), lip.z - depth)
    }

    pub fn neutral_positions(&self) -> Vec<Vec3> {
        self.vertices.iter().map(|v| self.neutral_position(v)).collect()
    }

    // ----- landmarks and groups -------------------------------------------

    fn lens_loop(&self, lens: &Lens, from: i32, to: i32) -> Vec<u32> {
        // Image left to right along the upper arc, then back along the lower.
        let j0 = lens.centre_row;
        let r = lens.rows;
        let g = |j: usize, s: i32| self.grid[j][col_index(s)];
        let mut out = vec![g(j0, from)];
        out.extend((1..r).map(|k| g(j0 - k, from)));
        out.extend((from..=to).map(|s| g(j0 - r, s)));
        out.extend((1..r).rev().map(|k| g(j0 - k, to)));
        out.push(g(j0, to));
        out.extend((1..r).map(|k| g(j0 + k, to)));
        out.extend((from..=to).rev().map(|s| g(j0 + r, s)));
        out.extend((1..r).rev().map(|k| g(j0 + k, from)));
        out
    }

    /// Outer lip loop, from the image-left corner (the character's right).
    pub fn mouth_loop(&self) -> Vec<u32> {
        self.lens_loop(&self.mouth, -self.mouth_corner, self.mouth_corner)
    }

    /// The two mouth corners: character's right (image left), then left.
    pub fn mouth_corners(&self) -> [u32; 2] {
        let jm = self.mouth.centre_row;
        [self.grid[jm][col_index(-self.mouth_corner)], self.grid[jm][col_index(self.mouth_corner)]]
    }

    /// Lid opening of the eye on `side` (+1 the character's left, +x).
    pub fn eye_loop(&self, side: f64) -> Vec<u32> {
        let (a, b) = self.eye_cols;
        let lens = if side > 0.0 { &self.eyes[0] } else { &self.eyes[1] };
        if side > 0.0 { self.lens_loop(lens, a, b) } else { self.lens_loop(lens, -b, -a) }
    }

    /// The brow line on `side`, image left to right.
    pub fn brow_chain(&self, side: f64) -> Vec<u32> {
        let (a, b) = self.brow_cols;
        let cols: Vec<i32> = if side > 0.0 { (a..=b).collect() } else { (-b..=-a).collect() };
        cols.into_iter().map(|s| self.grid[self.brow_row][col_index(s)]).collect()
    }

    pub fn bag_vertices(&self) -> Vec<u32> {
        let mut b = self.bag.clone();
        b.sort_unstable();
        b
    }

    pub fn skin_vertices(&self) -> Vec<u32> {
        (0..self.vertices.len() as u32).filter(|&v| !matches!(self.vertices[v as usize].kind, Kind::Bag { .. })).collect()
    }

    /// The front of the head: the default region of interest.
    pub fn face_vertices(&self) -> Vec<u32> {
        (0..self.vertices.len() as u32)
            .filter(|&v| {
                let x = self.vertices[v as usize];
                !matches!(x.kind, Kind::Bag { .. }) && x.phi.abs() < 75.0 && (45.0..=140.0).contains(&x.theta)
            })
            .collect()
    }

    /// Upper and lower lid arcs of an eye (degrees) at `phi`.
    pub fn eye_arcs(&self, side: f64, phi: f64) -> (f64, f64) {
        let lens = if side > 0.0 { &self.eyes[0] } else { &self.eyes[1] };
        lens.arcs(phi)
    }

    /// Longitudes (degrees) of an eye's corners, inner then outer, on `side`.
    pub fn eye_corner_phis(&self, side: f64) -> (f64, f64) {
        (side * column_phi(self.eye_cols.0).to_degrees(), side * column_phi(self.eye_cols.1).to_degrees())
    }

    /// Longitude of the mouth corners (degrees, positive).
    pub fn mouth_corner_phi(&self) -> f64 {
        self.mouth.phi1
    }
}
