//! Laplacian Surface Editing (O. Sorkine, D. Cohen-Or, Y. Lipman, M. Alexa,
//! C. Rössl, H.-P. Seidel, SGP 2004) with the implicit, linearised
//! similarity transform of every one-ring.
//!
//! For each vertex `i` of the region of interest, with `L` the normalised
//! Laplacian and `delta_i = L(X)_i` the differential coordinate of the rest
//! geometry `X`, the energy term is `|| T_i(V) delta_i - L(V)_i ||^2`, where
//! `T_i = s I + [h]x` (plus a translation) is the least-squares similarity
//! mapping the rest ring `{i} + N(i)` onto the unknown ring of `V`:
//! `(s, h, t) = M_i V_ring` with `M_i = (A_i^T A_i)^-1 A_i^T` from the rest
//! ring. So each term is linear in `V`: one sparse least-squares problem in
//! all three coordinates at once, `K V ~ 0`.
//!
//! sketchface deforms *from* `B_tmp` (the F1 result) but prepares on the
//! rig's neutral, so the factorisation is reused for every stroke: with
//! `K = K(neutral)` the energy is `|| K (V - B_tmp) ||^2` (plus a tiny
//! regulariser, below). When `B_tmp` is the neutral this is exactly the
//! method; otherwise it differs from rebuilding `K` on `B_tmp` only in terms
//! of second order (F1's motion times F2's correction), and keeps `B_tmp`'s
//! details because `B_tmp` itself has zero energy. Constrained vertices are
//! eliminated (they land exactly); vertices outside the ROI stay at the input.
//!
//! Near-null modes: on ICT, with ROI = face area and only mouth landmarks
//! constrained, parts far from every constraint and loosely tied to the rest
//! (the nostril cavities) can rotate and scale almost for free; without care
//! they swing out by centimetres. A regulariser `mu ||V - B_tmp||^2`, with
//! `mu` a small fraction of the mean diagonal (`regularization`, default
//! 1e-4), removes those modes and changes well-determined motion by about
//! that fraction. See BENCHMARKS.md for the measurement.

use sketchface_core::{Error, Result, Topology, Vec3};
use sketchface_geometry::partition::{Role, check_manifold};
use sketchface_geometry::{Laplacian, LaplacianKind, Partition, Precision, SpdSolver, rotation};

/// F2's settings.
#[derive(Clone, Debug, PartialEq)]
pub struct LseOptions {
    /// Rotation refinement passes after the linearised solve (default 0:
    /// the method as published; F2's corrections after F1 are small).
    /// The linearised `s I + [h]x` cannot represent large rotations exactly
    /// (about an axis in the surface it scales that axis by `s`); each pass
    /// measures every ring's rotation on the current result (polar
    /// decomposition), rotates the differential coordinates by it, and
    /// solves `L V = R delta` with the same constraints (a second matrix,
    /// also factored once). Use 1 for large edits: at 45 degrees it keeps
    /// edge lengths 10x better than plain Laplacian editing where the pure
    /// linear solve manages 1.1x. Each pass costs about 5 ms on ICT's face.
    pub refine: usize,
    /// Laplacian weights (default cotangent).
    pub laplacian: LaplacianKind,
    /// Whether to use the implicit transforms `T_i` (true: LSE). `false` is
    /// plain Laplacian editing, kept only to compare against.
    pub transforms: bool,
    /// Regulariser `mu` as a fraction of the mean diagonal.
    pub regularization: f64,
    /// How far F2's correction reaches, in the mesh's length units (0: no
    /// limit beyond `regularization`). Each free vertex `i` gets the
    /// regulariser `mu_i = mean diagonal * (h_i / falloff)^4`, `h_i` its
    /// mean edge length at rest: a correction then fades over about
    /// `falloff` whatever the mesh's density (the energy is a squared
    /// Laplacian, so a screen of strength `mu` fades over `h mu^(-1/4)`).
    /// The larger of this and `regularization` applies.
    pub falloff: f64,
    /// A falloff per vertex (#V, length units), in place of `falloff`
    /// where given: F2's reach following the correction (see
    /// [`crate::Adaptive`]). `reach` then counts local falloffs.
    pub falloff_field: Option<std::sync::Arc<[f64]>>,
    /// Weight of the energy rows at and next to the constrained vertices
    /// (1: every row alike). Heavier rims keep the one-rings around the
    /// landmarks (the lip's and lid's edges) closer to a similarity of
    /// `B_tmp`'s, so thin triangles there turn less.
    pub rim: f64,
    /// The factors' precision (default [`Precision::F64`]; jobs use
    /// [`Precision::Auto`]: single where it solves the system to
    /// [`sketchface_geometry::spd::AUTO_TOLERANCE`], which halves the
    /// solve's time and the factor's memory).
    pub precision: Precision,
    /// How far from the constrained vertices F2 solves, in multiples of
    /// `falloff` (default 8; 0: the whole ROI). The correction decays
    /// about tenfold per 1.3 falloffs along the surface (ICT, measured in
    /// BENCHMARKS.md): at 8 falloffs it is below a millionth of the
    /// largest, so the ROI's vertices farther than that (along the mesh's
    /// edges) are held at the input, which cuts the system to what F2
    /// moves. No effect when `falloff` is 0.
    pub reach: f64,
    /// How the deformation's system is solved (default
    /// [`SystemSolver::Auto`]).
    pub solver: SystemSolver,
    /// Weights each vertex's rows (and its screen) by the ROI's mean vertex
    /// area over its own at rest (bounded to 1e-2..1e2). The normalised
    /// rows measure about `A_i * Laplacian`, so unweighted the energy counts
    /// each vertex by its area squared where the continuous energy counts
    /// it by its area: dense parts (lids, lips) are then soft and F2's
    /// correction bends there. With the weights the energy is the same
    /// whatever the mesh's density. Default false: on the truth set it
    /// smooths F2 (the largest curvature change falls on 21 of 26
    /// examples) but moves some in-span errors up by 1e-4 cm
    /// (BENCHMARKS.md, issue 19).
    pub area_weights: bool,
}

/// How F2's coupled x/y/z system is solved.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SystemSolver {
    /// Factored once (supernodal Cholesky), two triangular sweeps a solve.
    Direct,
    /// Conjugate gradients without assembling the system, preconditioned
    /// by the factor of its scalar Laplacian part (one per coordinate),
    /// each solve started from the last one's answer: no factor of the
    /// coupled system, so preparing costs about a tenth, a solve about
    /// ten sweeps of the scalar factor (BENCHMARKS.md, issue 23).
    Iterative,
    /// Iterative from [`ITERATIVE_FROM`] free vertices, else direct.
    #[default]
    Auto,
}

/// [`SystemSolver::Auto`]'s switch, in free vertices: below it the direct
/// factor is cheap to prepare and its solve the fastest (ICT's systems,
/// 4,800-9,400 free vertices); above it the factor's n^1.5 cost dominates
/// a run (BENCHMARKS.md, issue 23).
pub const ITERATIVE_FROM: usize = 15_000;

/// The iterative solve stops at this relative residual `|b - A x| / |b|`
/// (its answer is then as close to the exact one as a single-precision
/// factor's, BENCHMARKS.md).
pub const ITERATIVE_TOLERANCE: f64 = 1e-6;

/// The largest coupled factor built on another thread for an edit
/// session, in entries (9 times the scalar factor's: 3x3 blocks on its
/// graph). Above it solves stay iterative, so an editing session keeps the
/// iterative solve's memory: at 106k vertices the factor has 20.5 M entries
/// (the session's peak 0.4 GB), at 422k it would take the peak from 0.78
/// to 1.8 GB (BENCHMARKS.md, issue 23).
pub const BACKGROUND_FACTOR_LIMIT: usize = 50_000_000;

/// The most conjugate-gradient steps a solve takes before it falls back to
/// factoring the system.
pub const ITERATIVE_MAX_STEPS: usize = 500;

impl Default for LseOptions {
    fn default() -> Self {
        Self {
            laplacian: LaplacianKind::Cotangent,
            transforms: true,
            regularization: 1e-4,
            refine: 0,
            falloff: 0.0,
            falloff_field: None,
            rim: 1.0,
            precision: Precision::F64,
            reach: DEFAULT_REACH,
            solver: SystemSolver::Auto,
            area_weights: false,
        }
    }
}

/// [`LseOptions::reach`]'s default, in falloffs.
pub const DEFAULT_REACH: f64 = 8.0;

/// The vertices within `limit` of a constrained vertex along the edges of
/// `neighbors` (Dijkstra, stopped at `limit`), restricted to `in_roi`.
///
/// With `field` (a falloff per vertex), an edge counts its length over the
/// mean of its ends' falloffs, and `limit` is in falloffs.
fn within_reach(
    constrained: &[u32],
    in_roi: &[bool],
    neighbors: (&[u32], &[u32]),
    rest: &[Vec3],
    limit: f64,
    field: Option<&[f64]>,
) -> Vec<u32> {
    use std::cmp::Reverse;
    let (offsets, adjacent) = neighbors;
    let mut dist = vec![f64::INFINITY; in_roi.len()];
    let mut heap = std::collections::BinaryHeap::new();
    for &c in constrained {
        dist[c as usize] = 0.0;
        heap.push(Reverse((0u64, c)));
    }
    // Non-negative f64s order as their bit patterns.
    while let Some(Reverse((bits, v))) = heap.pop() {
        let d = f64::from_bits(bits);
        if d > dist[v as usize] {
            continue;
        }
        for &u in &adjacent[offsets[v as usize] as usize..offsets[v as usize + 1] as usize] {
            if !in_roi[u as usize] {
                continue;
            }
            let length = (rest[u as usize] - rest[v as usize]).norm();
            let du = d + field.map_or(length, |f| 2.0 * length / (f[u as usize] + f[v as usize]));
            if du <= limit && du < dist[u as usize] {
                dist[u as usize] = du;
                heap.push(Reverse((du.to_bits(), u)));
            }
        }
    }
    (0..in_roi.len() as u32).filter(|&v| in_roi[v as usize] && dist[v as usize].is_finite()).collect()
}

/// One least-squares row block: `d` rows over the `d` coordinates of the
/// ring's vertices, row-major `d x (d * ring.len())`.
struct RowBlock {
    ring: Vec<u32>,
    k: Vec<f64>,
}

/// Laplacian row of vertex `i`: ring `{i} + N(i)` and coefficients
/// `L(V)_i = V_i - sum_j c_j V_j` (`c_j = w_j / sum w`).
fn laplacian_row(i: usize, lap: &Laplacian) -> (Vec<u32>, Vec<f64>) {
    let (nb, w) = lap.row(i);
    let total: f64 = w.iter().sum();
    let mut ring = Vec::with_capacity(nb.len() + 1);
    ring.push(i as u32);
    ring.extend_from_slice(nb);
    let mut coef = vec![1.0];
    coef.extend(w.iter().map(|wj| -wj / total));
    (ring, coef)
}

/// Rows of `T delta` in terms of `(s, h1, h2, h3)` for `T = s I + [h]x`.
fn t_delta(d: &Vec3) -> [[f64; 4]; 3] {
    [[d.x, 0.0, d.z, -d.y], [d.y, -d.z, 0.0, d.x], [d.z, d.y, -d.x, 0.0]]
}

/// Rows of the similarity-fit matrix `A` for one rest point `x`: the
/// coefficients of `(s, h1, h2, h3, tx, ty, tz)` in `T x + t`.
fn fit_rows(x: &Vec3) -> [[f64; 7]; 3] {
    [[x.x, 0.0, x.z, -x.y, 1.0, 0.0, 0.0], [x.y, -x.z, 0.0, x.x, 0.0, 1.0, 0.0], [x.z, x.y, -x.x, 0.0, 0.0, 0.0, 1.0]]
}

/// `M_i = (A^T A)^-1 A^T` restricted to `(s, h1, h2, h3)`: 4 x 3r,
/// row-major (pseudo-inverse when the ring is degenerate).
fn similarity_fit(ring: &[u32], rest: &[Vec3]) -> Vec<f64> {
    let r = ring.len();
    let mut ata = nalgebra::SMatrix::<f64, 7, 7>::zeros();
    for &v in ring {
        for row in fit_rows(&rest[v as usize]) {
            let a = nalgebra::SVector::<f64, 7>::from(row);
            ata += a * a.transpose();
        }
    }
    let inv = match ata.cholesky() {
        Some(c) if c.l_dirty().diagonal().min() > 1e-9 * ata.amax().sqrt() => c.inverse(),
        _ => ata.pseudo_inverse(1e-12 * ata.amax().max(1e-300)).unwrap_or_else(|_| nalgebra::SMatrix::zeros()),
    };
    let mut out = vec![0.0; 4 * 3 * r];
    for (a, &v) in ring.iter().enumerate() {
        for (d, row) in fit_rows(&rest[v as usize]).iter().enumerate() {
            for q in 0..4 {
                out[q * 3 * r + 3 * a + d] = (0..7).map(|c| inv[(q, c)] * row[c]).sum();
            }
        }
    }
    out
}

/// The LSE row block of vertex `i` (3 x 3r): `L(V)_i - T_i(V) delta_i`.
fn lse_block(ring: &[u32], coef: &[f64], fit: Option<&[f64]>, rest: &[Vec3]) -> RowBlock {
    let r = ring.len();
    let mut k = vec![0.0; 9 * r];
    for (q, &c) in coef.iter().enumerate() {
        for d in 0..3 {
            k[d * 3 * r + 3 * q + d] += c;
        }
    }
    if let Some(m) = fit {
        let delta: Vec3 = ring.iter().zip(coef).map(|(&v, &c)| c * rest[v as usize]).sum();
        let td = t_delta(&delta);
        for d in 0..3 {
            for col in 0..3 * r {
                k[d * 3 * r + col] -= (0..4).map(|q| td[d][q] * m[q * 3 * r + col]).sum::<f64>();
            }
        }
    }
    RowBlock { ring: ring.to_vec(), k }
}

/// Per vertex, the ROI's mean vertex area over the vertex's own (a third
/// of its triangles' areas at rest), bounded to [1e-2, 1e2]; 1 outside the ROI.
fn area_weights(topology: &Topology, rest: &[Vec3], in_roi: &[bool]) -> Vec<f64> {
    let mut area = vec![0.0; rest.len()];
    for t in topology.triangles() {
        let [a, b, c] = t.map(|v| rest[v as usize]);
        let third = (b - a).cross(&(c - a)).norm() / 6.0;
        for v in t {
            area[*v as usize] += third;
        }
    }
    let (sum, count) = area.iter().zip(in_roi).filter(|(_, r)| **r).fold((0.0, 0usize), |(s, c), (a, _)| (s + a, c + 1));
    let mean = sum / count.max(1) as f64;
    area.iter().zip(in_roi).map(|(&a, &r)| if r && a > 0.0 { (mean / a).clamp(1e-2, 1e2) } else { 1.0 }).collect()
}

/// Per free vertex, `(h_i / falloff)^4` (empty when `falloff` is 0): see
/// [`LseOptions::falloff`].
fn falloff_screen(partition: &Partition, lap: &Laplacian, rest: &[Vec3], falloff: f64, field: Option<&[f64]>) -> Vec<f64> {
    if field.is_none() && (falloff.is_nan() || falloff <= 0.0) {
        return Vec::new();
    }
    partition
        .free
        .iter()
        .map(|&u| {
            let (nb, _) = lap.row(u as usize);
            let h = nb.iter().map(|&j| (rest[j as usize] - rest[u as usize]).norm()).sum::<f64>() / nb.len().max(1) as f64;
            (h / field.map_or(falloff, |f| f[u as usize])).powi(4)
        })
        .collect()
}

/// The mean diagonal entry of `K_f^T K_f` for row blocks of dimension
/// `d` over `partition`'s free vertices: the scale of the regulariser.
fn mean_diagonal(rows: &[RowBlock], d: usize, partition: &Partition) -> f64 {
    let mut sum = 0.0;
    for row in rows {
        let rd = d * row.ring.len();
        for (a, &v) in row.ring.iter().enumerate() {
            if let Role::Free(_) = partition.role[v as usize] {
                for e in 0..d {
                    sum += row.k[e * rd + d * a..e * rd + d * (a + 1)].iter().map(|x| x * x).sum::<f64>();
                }
            }
        }
    }
    sum / (d * partition.free.len()).max(1) as f64
}

/// Assembles `K_f^T K_f` (+ `mu` on the diagonal, `mu` a multiple of
/// `mean`) of row blocks of
/// dimension `d` and factors it; also returns, per free vertex, the
/// `d x d` blocks of `K_f^T K_c` against constrained vertices.
#[allow(clippy::type_complexity)]
fn assemble(
    owner: &str,
    rows: &[RowBlock],
    d: usize,
    partition: &Partition,
    regularization: f64,
    screen: &[f64],
    mean: f64,
    precision: Precision,
) -> Result<(SpdSolver, Vec<Vec<(u32, Vec<f64>)>>)> {
    let n = partition.role.len();
    let mut incidence: Vec<Vec<(u32, u32)>> = vec![Vec::new(); n];
    for (b, row) in rows.iter().enumerate() {
        for (a, &v) in row.ring.iter().enumerate() {
            incidence[v as usize].push((b as u32, a as u32));
        }
    }
    let dd = d * d;
    let nf = partition.free.len();
    let mut col_ptr = vec![0usize];
    let mut row_idx = Vec::new();
    let mut val = Vec::new();
    let mut cross = vec![Vec::new(); nf];
    let mut slot = vec![u32::MAX; n];
    let mut touched: Vec<u32> = Vec::new();
    let mut blocks: Vec<f64> = Vec::new();
    let mut columns: Vec<Vec<(usize, f64)>> = vec![Vec::new(); d];
    for (fu, &u) in partition.free.iter().enumerate() {
        for &(b, au) in &incidence[u as usize] {
            let row = &rows[b as usize];
            let rd = d * row.ring.len();
            for (av, &v) in row.ring.iter().enumerate() {
                if partition.role[v as usize] == Role::Fixed {
                    continue;
                }
                let s = if slot[v as usize] == u32::MAX {
                    slot[v as usize] = touched.len() as u32;
                    touched.push(v);
                    blocks.extend(std::iter::repeat_n(0.0, dd));
                    touched.len() - 1
                } else {
                    slot[v as usize] as usize
                };
                // block(v, u)[r][c] += sum_e K[e][d av + r] * K[e][d au + c]
                for e in 0..d {
                    let krow = &row.k[e * rd..(e + 1) * rd];
                    for rr in 0..d {
                        let kv = krow[d * av + rr];
                        if kv == 0.0 {
                            continue;
                        }
                        for cc in 0..d {
                            blocks[s * dd + d * rr + cc] += kv * krow[d * au as usize + cc];
                        }
                    }
                }
            }
        }
        let mut order: Vec<usize> = (0..touched.len()).collect();
        order.sort_unstable_by_key(|&s| touched[s]);
        for c in &mut columns {
            c.clear();
        }
        for &s in &order {
            let blk = &blocks[s * dd..(s + 1) * dd];
            match partition.role[touched[s] as usize] {
                Role::Free(fv) => {
                    for (cc, col) in columns.iter_mut().enumerate() {
                        for rr in 0..d {
                            col.push((d * fv as usize + rr, blk[d * rr + cc]));
                        }
                    }
                }
                Role::Constrained(k) => cross[fu].push((k, blk.to_vec())),
                Role::Fixed => {}
            }
        }
        for s in touched.drain(..) {
            slot[s as usize] = u32::MAX;
        }
        blocks.clear();
        for col in &columns {
            for &(r, x) in col {
                row_idx.push(r);
                val.push(x);
            }
            col_ptr.push(row_idx.len());
        }
    }
    let unknowns = d * nf;
    if unknowns > 0 && (regularization > 0.0 || !screen.is_empty()) {
        for col in 0..unknowns {
            let mu = mean * regularization.max(screen.get(col / d).copied().unwrap_or(0.0));
            for k in col_ptr[col]..col_ptr[col + 1] {
                if row_idx[k] == col {
                    val[k] += mu;
                }
            }
        }
    }
    Ok((SpdSolver::from_csc_with(owner, unknowns, col_ptr, row_idx, val, d, precision)?, cross))
}

/// The rotation-refinement rows: `L(V)_i`, scalar per coordinate.
struct Refinement {
    /// Per ROI row: ring and Laplacian coefficients (shared with the fit).
    rows: Vec<(Vec<u32>, Vec<f64>)>,
    /// Per ROI row: the similarity fit `(s, h)` of the rest ring.
    fits: Vec<Vec<f64>>,
}

/// The coupled system, factored.
struct Direct {
    solver: SpdSolver,
    /// Per free vertex: `(constrained index, 3x3 block)` of `K_f^T K_c`.
    cross: Vec<Vec<(u32, Vec<f64>)>>,
}

/// The coupled system kept as its row blocks, solved by preconditioned
/// conjugate gradients.
struct Iterative {
    shared: std::sync::Arc<Shared>,
    /// Per block with a free vertex, where its free members start in
    /// `free_idx` (and, times 9, in `free_k`).
    free_ptr: Vec<u32>,
    /// Each such block's free members (indices into the free vertices).
    free_idx: Vec<u32>,
    /// Each such block's 3 rows restricted to its free members (row-major
    /// `3 x 3m`).
    free_k: Vec<f64>,
    /// Per free vertex, the regulariser on its diagonal.
    mu: Vec<f64>,
    /// The last answer (free unknowns, x/y/z interleaved): the next solve
    /// starts from it.
    last: std::sync::Mutex<Vec<f64>>,
    /// Solves so far: from the second on, the coupled system is factored
    /// on another thread, and solves use the factor once it is there.
    solves: std::sync::atomic::AtomicUsize,
}

/// What factoring the coupled system needs, shared with the thread that
/// does it.
struct Shared {
    blocks: Vec<RowBlock>,
    partition: Partition,
    regularization: f64,
    screen: Vec<f64>,
    mean: f64,
    precision: Precision,
    factor: std::sync::OnceLock<std::result::Result<Direct, String>>,
}

impl Shared {
    /// The coupled system's factor, built once (here, or waited for if
    /// another thread is building it).
    fn factor(&self) -> &std::result::Result<Direct, String> {
        self.factor.get_or_init(|| {
            assemble("deform.lse", &self.blocks, 3, &self.partition, self.regularization, &self.screen, self.mean, self.precision)
                .map(|(solver, cross)| Direct { solver, cross })
                .map_err(|e| e.to_string())
        })
    }
}

enum System {
    Direct(Box<Direct>),
    Iterative(Box<Iterative>),
}

/// F2 prepared for a mesh, a region of interest and a constrained set.
pub struct Lse {
    partition: Partition,
    system: System,
    /// The factor of the scalar rows `L(V)_i` (+ the regulariser): the
    /// refinement's system, and the iterative solve's preconditioner.
    scalar: Option<SpdSolver>,
    refinement: Option<Refinement>,
    passes: usize,
}

impl Lse {
    /// Prepares (assembles and factors) the system.
    ///
    /// `rest`: #V positions the operator is built on (the rig's neutral).
    ///
    /// # Errors
    /// [`Error::Invalid`] for bad constraint or ROI indices, a ROI part
    /// without constraint or fixed boundary, non-manifold geometry, or a
    /// singular system.
    pub fn new(topology: &Topology, rest: &[Vec3], constrained: &[u32], roi: Option<&[u32]>, options: &LseOptions) -> Result<Self> {
        const OWNER: &str = "deform.lse";
        let n = topology.vertex_count();
        if rest.len() != n {
            return Err(Error::invalid(OWNER, format!("{} rest positions for {n} vertices", rest.len()), "give the whole mesh"));
        }
        let lap = Laplacian::new(options.laplacian, topology, rest);
        // With the regulariser, a part of the ROI without any constraint or fixed
        // neighbour is well-posed: it stays at the input (ICT's teeth and eyes
        // in a whole-head ROI). Without it, such a part is singular: reject it.
        let require_anchors = options.regularization == 0.0;
        let whole = Partition::new(OWNER, n, constrained, roi, (&lap.offsets, &lap.neighbors), require_anchors)?;
        check_manifold(OWNER, topology, &whole.in_roi)?;
        let mut lrows: Vec<(Vec<u32>, Vec<f64>)> = (0..n).filter(|&i| whole.in_roi[i]).map(|i| laplacian_row(i, &lap)).collect();
        let area_weight = options.area_weights.then(|| area_weights(topology, rest, &whole.in_roi));
        if let Some(w) = &area_weight {
            for (ring, coef) in &mut lrows {
                let s = w[ring[0] as usize].sqrt();
                coef.iter_mut().for_each(|c| *c *= s);
            }
        }
        let mut fits: Vec<Vec<f64>> =
            if options.transforms { lrows.iter().map(|(ring, _)| similarity_fit(ring, rest)).collect() } else { Vec::new() };
        let mut blocks: Vec<RowBlock> =
            lrows.iter().enumerate().map(|(b, (ring, coef))| lse_block(ring, coef, fits.get(b).map(Vec::as_slice), rest)).collect();
        if options.rim != 1.0 {
            let mut near = vec![false; n];
            for &c in constrained {
                near[c as usize] = true;
                let (nb, _) = lap.row(c as usize);
                for &j in nb {
                    near[j as usize] = true;
                }
            }
            let w = options.rim.sqrt();
            for (b, (ring, _)) in lrows.iter().enumerate() {
                if near[ring[0] as usize] {
                    blocks[b].k.iter_mut().for_each(|x| *x *= w);
                }
            }
        }
        // The regulariser's scale, from the whole ROI: the same whether or
        // not the system is cut to F2's reach.
        let mean = mean_diagonal(&blocks, 3, &whole);
        // The scalar rows' mean diagonal, without building their blocks.
        let refine_mean = if options.transforms {
            let sum: f64 = lrows
                .iter()
                .flat_map(|(ring, coef)| ring.iter().zip(coef))
                .filter(|(v, _)| matches!(whole.role[**v as usize], Role::Free(_)))
                .map(|(_, c)| c * c)
                .sum();
            sum / whole.free.len().max(1) as f64
        } else {
            0.0
        };
        let field = options.falloff_field.as_deref();
        if let Some(f) = field
            && (f.len() != n || f.iter().any(|x| !(x.is_finite() && *x > 0.0)))
        {
            return Err(Error::invalid(
                OWNER,
                format!("a falloff field of {} values for {n} vertices", f.len()),
                "give one positive falloff per vertex",
            ));
        }
        let limit = if field.is_some() { options.reach } else { options.reach * options.falloff };
        let mut partition = whole;
        if limit > 0.0 && limit.is_finite() {
            let near = within_reach(&partition.constrained, &partition.in_roi, (&lap.offsets, &lap.neighbors), rest, limit, field);
            if near.len() < partition.in_roi.iter().filter(|&&r| r).count() {
                partition = Partition::new(OWNER, n, constrained, Some(&near), (&lap.offsets, &lap.neighbors), require_anchors)?;
                let keep: Vec<bool> = lrows.iter().map(|(ring, _)| partition.in_roi[ring[0] as usize]).collect();
                let mut it = keep.iter();
                blocks.retain(|_| *it.next().unwrap_or(&false));
                let mut it = keep.iter();
                lrows.retain(|_| *it.next().unwrap_or(&false));
                if !fits.is_empty() {
                    let mut it = keep.iter();
                    fits.retain(|_| *it.next().unwrap_or(&false));
                }
            }
        }
        let mut screen = falloff_screen(&partition, &lap, rest, options.falloff, field);
        if let Some(w) = &area_weight {
            for (s, &u) in screen.iter_mut().zip(&partition.free) {
                *s *= w[u as usize];
            }
        }
        let iterative = match options.solver {
            SystemSolver::Direct => false,
            SystemSolver::Iterative => true,
            SystemSolver::Auto => partition.free.len() >= ITERATIVE_FROM,
        };
        let refine = options.transforms && options.refine > 0;
        let scalar = if refine || iterative {
            // Without transforms the coupled system is this one per
            // coordinate, with the same mean diagonal.
            let scale = if options.transforms { refine_mean } else { mean };
            let scalar: Vec<RowBlock> = lrows.iter().map(|(ring, coef)| RowBlock { ring: ring.clone(), k: coef.clone() }).collect();
            Some(assemble(OWNER, &scalar, 1, &partition, options.regularization, &screen, scale, options.precision)?.0)
        } else {
            None
        };
        let system = if iterative {
            let free_block = |b: &RowBlock| b.ring.iter().any(|&v| matches!(partition.role[v as usize], Role::Free(_)));
            blocks.retain(free_block);
            let (mut free_ptr, mut free_idx, mut free_k) = (vec![0u32], Vec::new(), Vec::new());
            for b in &blocks {
                let rd = 3 * b.ring.len();
                let members: Vec<(usize, u32)> = b
                    .ring
                    .iter()
                    .enumerate()
                    .filter_map(|(a, &v)| match partition.role[v as usize] {
                        Role::Free(f) => Some((a, f)),
                        _ => None,
                    })
                    .collect();
                for e in 0..3 {
                    for &(a, _) in &members {
                        free_k.extend_from_slice(&b.k[e * rd + 3 * a..e * rd + 3 * a + 3]);
                    }
                }
                free_idx.extend(members.iter().map(|m| m.1));
                free_ptr.push(free_idx.len() as u32);
            }
            let mu = (0..partition.free.len()).map(|f| mean * options.regularization.max(screen.get(f).copied().unwrap_or(0.0))).collect();
            let shared = Shared {
                blocks,
                partition: partition.clone(),
                regularization: options.regularization,
                screen,
                mean,
                precision: options.precision,
                factor: std::sync::OnceLock::new(),
            };
            System::Iterative(Box::new(Iterative {
                shared: std::sync::Arc::new(shared),
                free_ptr,
                free_idx,
                free_k,
                mu,
                last: std::sync::Mutex::new(Vec::new()),
                solves: std::sync::atomic::AtomicUsize::new(0),
            }))
        } else {
            let (solver, cross) = assemble(OWNER, &blocks, 3, &partition, options.regularization, &screen, mean, options.precision)?;
            System::Direct(Box::new(Direct { solver, cross }))
        };
        let refinement = refine.then_some(Refinement { rows: lrows, fits });
        Ok(Self { partition, system, scalar, refinement, passes: options.refine })
    }

    /// Whether the factors are kept in single precision.
    pub fn is_single(&self) -> bool {
        match &self.system {
            System::Direct(d) => d.solver.is_single(),
            System::Iterative(_) => self.scalar.as_ref().is_some_and(SpdSolver::is_single),
        }
    }

    /// Whether the coupled system is solved iteratively.
    pub fn is_iterative(&self) -> bool {
        matches!(self.system, System::Iterative(_))
    }

    /// Whether the coupled system has its factor: always when direct; when
    /// iterative, once the thread that the second solve started has built it
    /// (below [`BACKGROUND_FACTOR_LIMIT`]).
    pub fn is_factored(&self) -> bool {
        match &self.system {
            System::Direct(_) => true,
            System::Iterative(it) => it.shared.factor.get().is_some_and(std::result::Result::is_ok),
        }
    }

    /// The vertex split.
    pub fn partition(&self) -> &Partition {
        &self.partition
    }

    fn check(&self, input: &[Vec3], targets: &[Vec3]) -> Result<()> {
        let p = &self.partition;
        if input.len() != p.role.len() {
            return Err(Error::invalid(
                "deform.lse",
                format!("{} input positions for {} vertices", input.len(), p.role.len()),
                "give the whole mesh",
            ));
        }
        if targets.len() != p.constrained.len() {
            return Err(Error::invalid(
                "deform.lse",
                format!("{} targets for {} constrained vertices", targets.len(), p.constrained.len()),
                "give one target per constrained vertex",
            ));
        }
        if let Some(k) = targets.iter().position(|t| !t.iter().all(|c| c.is_finite())) {
            return Err(Error::invalid(
                "deform.lse",
                format!("target of vertex {} is not finite: {:?}", p.constrained[k], targets[k]),
                "give finite coordinates",
            ));
        }
        if let Some(v) = sketchface_core::mesh::first_non_finite(input) {
            return Err(Error::invalid("deform.lse", format!("input vertex {v} is not finite"), "give finite input positions"));
        }
        Ok(())
    }

    /// Deforms `input` (#V) so constrained vertices reach `targets` (one per
    /// constrained vertex, in order).
    ///
    /// # Errors
    /// [`Error::Invalid`] for a wrong count or non-finite values.
    pub fn solve(&self, input: &[Vec3], targets: &[Vec3]) -> Result<Vec<Vec3>> {
        self.solve_with_passes(input, targets, self.passes)
    }

    /// [`Lse::solve`] with `passes` rotation-refinement passes instead of
    /// the prepared number (0: the linearised solve alone, for previews).
    ///
    /// # Errors
    /// As [`Lse::solve`].
    pub fn solve_with_passes(&self, input: &[Vec3], targets: &[Vec3], passes: usize) -> Result<Vec<Vec3>> {
        self.check(input, targets)?;
        let p = &self.partition;
        let u_c: Vec<Vec3> = p.constrained.iter().zip(targets).map(|(&v, t)| t - input[v as usize]).collect();
        let w = match &self.system {
            System::Direct(d) => d.solve(p, &u_c),
            System::Iterative(it) => self.solve_iteratively(it, &u_c)?,
        };
        let mut out = input.to_vec();
        for (fu, &v) in p.free.iter().enumerate() {
            out[v as usize] += w[fu];
        }
        for (&v, t) in p.constrained.iter().zip(targets) {
            out[v as usize] = *t;
        }
        if let Some(refinement) = &self.refinement {
            for _ in 0..passes {
                out = self.refine(refinement, input, &out);
            }
        }
        Ok(out)
    }

    /// One rotation-refinement pass from the current result `current`, in
    /// displacement form `V = input + W`:
    /// `min sum_i || L(W)_i - (R_i - I) delta_i ||^2 + mu ||W||^2`.
    fn refine(&self, r: &Refinement, input: &[Vec3], current: &[Vec3]) -> Vec<Vec3> {
        let p = &self.partition;
        let nf = p.free.len();
        let mut rhs = vec![0.0; 3 * nf];
        for ((ring, coef), fit) in r.rows.iter().zip(&r.fits) {
            let rot = ring_rotation(ring, coef, fit, input, current);
            let delta: Vec3 = ring.iter().zip(coef).map(|(&v, &c)| c * input[v as usize]).sum();
            let mut b = rot * delta - delta;
            for (&v, &c) in ring.iter().zip(coef) {
                if let Role::Constrained(_) = p.role[v as usize] {
                    b -= c * (current[v as usize] - input[v as usize]);
                }
            }
            for (&v, &c) in ring.iter().zip(coef) {
                if let Role::Free(fv) = p.role[v as usize] {
                    for d in 0..3 {
                        rhs[d * nf + fv as usize] += c * b[d];
                    }
                }
            }
        }
        if let Some(scalar) = &self.scalar {
            scalar.solve_columns(&mut rhs);
        }
        let mut out = current.to_vec();
        for (fu, &v) in p.free.iter().enumerate() {
            out[v as usize] = input[v as usize] + Vec3::new(rhs[fu], rhs[nf + fu], rhs[2 * nf + fu]);
        }
        out
    }
}

impl Direct {
    /// The free vertices' displacements for the constrained ones' `u_c`.
    fn solve(&self, p: &Partition, u_c: &[Vec3]) -> Vec<Vec3> {
        let mut rhs = vec![0.0; 3 * p.free.len()];
        for (fu, list) in self.cross.iter().enumerate() {
            for (k, blk) in list {
                let u = u_c[*k as usize];
                for cc in 0..3 {
                    rhs[3 * fu + cc] -= (0..3).map(|rr| blk[3 * rr + cc] * u[rr]).sum::<f64>();
                }
            }
        }
        self.solver.solve_columns(&mut rhs);
        rhs.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect()
    }
}

impl Iterative {
    /// `y = A x` for the free unknowns (x/y/z interleaved):
    /// `sum_b K_b^T K_b x + mu x`, never assembled.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        for (f, m) in self.mu.iter().enumerate() {
            for c in 0..3 {
                y[3 * f + c] = m * x[3 * f + c];
            }
        }
        for w in self.free_ptr.windows(2) {
            let (lo, hi) = (w[0] as usize, w[1] as usize);
            let idx = &self.free_idx[lo..hi];
            let m3 = 3 * idx.len();
            let k = &self.free_k[9 * lo..9 * hi];
            let mut t = [0.0; 3];
            for (e, te) in t.iter_mut().enumerate() {
                let row = &k[e * m3..(e + 1) * m3];
                for (j, &f) in idx.iter().enumerate() {
                    let xf = &x[3 * f as usize..3 * f as usize + 3];
                    *te += row[3 * j] * xf[0] + row[3 * j + 1] * xf[1] + row[3 * j + 2] * xf[2];
                }
            }
            for (j, &f) in idx.iter().enumerate() {
                let yf = &mut y[3 * f as usize..3 * f as usize + 3];
                for (c, yc) in yf.iter_mut().enumerate() {
                    *yc += k[3 * j + c] * t[0] + k[m3 + 3 * j + c] * t[1] + k[2 * m3 + 3 * j + c] * t[2];
                }
            }
        }
    }

    /// `-K_f^T K_c u_c` (x/y/z interleaved).
    fn rhs(&self, u_c: &[Vec3]) -> Vec<f64> {
        let p = &self.shared.partition;
        let mut b = vec![0.0; 3 * p.free.len()];
        for blk in &self.shared.blocks {
            let rd = 3 * blk.ring.len();
            let mut t = [0.0; 3];
            let mut any = false;
            for (a, &v) in blk.ring.iter().enumerate() {
                if let Role::Constrained(k) = p.role[v as usize] {
                    any = true;
                    let u = u_c[k as usize];
                    for (e, te) in t.iter_mut().enumerate() {
                        *te += (0..3).map(|c| blk.k[e * rd + 3 * a + c] * u[c]).sum::<f64>();
                    }
                }
            }
            if !any {
                continue;
            }
            for (a, &v) in blk.ring.iter().enumerate() {
                if let Role::Free(f) = p.role[v as usize] {
                    for c in 0..3 {
                        b[3 * f as usize + c] -= (0..3).map(|e| blk.k[e * rd + 3 * a + c] * t[e]).sum::<f64>();
                    }
                }
            }
        }
        b
    }

    /// `z = P^-1 r`: the scalar factor applied to each coordinate.
    fn precondition(scalar: &SpdSolver, r: &[f64], z: &mut [f64], columns: &mut [f64]) {
        let nf = r.len() / 3;
        for f in 0..nf {
            for c in 0..3 {
                columns[c * nf + f] = r[3 * f + c];
            }
        }
        scalar.solve_columns(columns);
        for f in 0..nf {
            for c in 0..3 {
                z[3 * f + c] = columns[c * nf + f];
            }
        }
    }
}

/// Euclidean inner product.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

impl Lse {
    /// The free vertices' displacements by preconditioned conjugate
    /// gradients, started from the last answer when that is closer than
    /// zero; a factor of the coupled system if they do not converge.
    fn solve_iteratively(&self, it: &Iterative, u_c: &[Vec3]) -> Result<Vec<Vec3>> {
        let factor_error = |e: &String| Error::invalid("deform.lse", e.clone(), "report this bug");
        if let Some(factor) = it.shared.factor.get() {
            return factor.as_ref().map(|d| d.solve(&self.partition, u_c)).map_err(factor_error);
        }
        let small = self.scalar.as_ref().is_some_and(|s| 9 * s.factor_nnz() <= BACKGROUND_FACTOR_LIMIT);
        if it.solves.fetch_add(1, std::sync::atomic::Ordering::Relaxed) == 1 && small {
            // Solved again: an edit session. Factor on another thread; a
            // failed spawn leaves the solves iterative.
            let shared = std::sync::Arc::clone(&it.shared);
            let _ = std::thread::Builder::new().name("deform.lse factor".into()).spawn(move || {
                let _ = shared.factor();
            });
        }
        let nf = self.partition.free.len();
        let n3 = 3 * nf;
        let b = it.rhs(u_c);
        let b_norm = dot(&b, &b).sqrt();
        if b_norm == 0.0 {
            return Ok(vec![Vec3::zeros(); nf]);
        }
        let Some(scalar) = &self.scalar else {
            return Err(Error::invalid("deform.lse", "the iterative solve has no preconditioner", "report this bug"));
        };
        let mut q = vec![0.0; n3];
        let mut x = it.last.lock().unwrap_or_else(std::sync::PoisonError::into_inner).clone();
        let mut r = b.clone();
        if x.len() == n3 {
            it.apply(&x, &mut q);
            r.iter_mut().zip(&q).for_each(|(ri, qi)| *ri -= qi);
            if dot(&r, &r) >= b_norm * b_norm {
                x.iter_mut().for_each(|v| *v = 0.0);
                r.copy_from_slice(&b);
            }
        } else {
            x = vec![0.0; n3];
        }
        let goal = ITERATIVE_TOLERANCE * b_norm;
        let mut columns = vec![0.0; n3];
        let mut z = vec![0.0; n3];
        Iterative::precondition(scalar, &r, &mut z, &mut columns);
        let mut d = z.clone();
        let mut rz = dot(&r, &z);
        let mut converged = dot(&r, &r).sqrt() <= goal;
        for _ in 0..ITERATIVE_MAX_STEPS {
            if converged {
                break;
            }
            it.apply(&d, &mut q);
            let dq = dot(&d, &q);
            if !(dq > 0.0 && rz.is_finite()) {
                break;
            }
            let alpha = rz / dq;
            for i in 0..n3 {
                x[i] += alpha * d[i];
                r[i] -= alpha * q[i];
            }
            converged = dot(&r, &r).sqrt() <= goal;
            Iterative::precondition(scalar, &r, &mut z, &mut columns);
            let rz_next = dot(&r, &z);
            let beta = rz_next / rz;
            rz = rz_next;
            for i in 0..n3 {
                d[i] = z[i] + beta * d[i];
            }
        }
        if converged && x.iter().all(|v| v.is_finite()) {
            let w = x.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
            *it.last.lock().unwrap_or_else(std::sync::PoisonError::into_inner) = x;
            return Ok(w);
        }
        it.shared.factor().as_ref().map(|d| d.solve(&self.partition, u_c)).map_err(factor_error)
    }
}

/// The rotation of a ring from `input` to `current`: from the linearised
/// fit `(s, h)` when small (angle `atan(|h| / s)` about `h`), by polar
/// decomposition (Kabsch) when larger than 0.05 rad.
fn ring_rotation(ring: &[u32], coef: &[f64], fit: &[f64], input: &[Vec3], current: &[Vec3]) -> nalgebra::Matrix3<f64> {
    let r3 = 3 * ring.len();
    // The fit was built on the rest geometry; applied to the displacement it
    // gives the change of (s, h) from the input (identity) to `current`.
    let mut sh = [1.0, 0.0, 0.0, 0.0];
    for (q, item) in sh.iter_mut().enumerate() {
        for (a, &v) in ring.iter().enumerate() {
            let du = current[v as usize] - input[v as usize];
            for d in 0..3 {
                *item += fit[q * r3 + 3 * a + d] * du[d];
            }
        }
    }
    let h = Vec3::new(sh[1], sh[2], sh[3]);
    let angle = h.norm().atan2(sh[0]);
    if angle < 1e-12 {
        return nalgebra::Matrix3::identity();
    }
    if angle < 0.05 {
        return *nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(h), angle).matrix();
    }
    let (ci, xi) = (current[ring[0] as usize], input[ring[0] as usize]);
    let mut cov = nalgebra::Matrix3::zeros();
    for (&v, &c) in ring.iter().zip(coef).skip(1) {
        rotation::accumulate(&mut cov, -c, &(input[v as usize] - xi), &(current[v as usize] - ci));
    }
    rotation::fit_rotation(&cov)
}
