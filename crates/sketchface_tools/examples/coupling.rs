//! How a job's regions share F1's shapes (issue 23, item 4): whether an
//! edit of one stroke could leave another region's search problem as it
//! was. Per region, the shapes whose deltas at its landmarks are nonzero
//! (and above a thousandth of the largest), how many shapes each pair of
//! regions shares, and how many of F1's Hessian's off-diagonal entries are
//! nonzero. Regions sharing no shape (and no Hessian entry between their
//! shapes) would be independent problems; sharing them, a region's search
//! depends on every other region's targets.
//!
//! `cargo run --release -p sketchface_tools --example coupling -- [JOB.rhai]`
//! (default: examples/ict-surprised/job.rhai).
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path =
        std::env::args().nth(1).unwrap_or_else(|| concat!(env!("CARGO_MANIFEST_DIR"), "/../../examples/ict-surprised/job.rhai").into());
    let mut loaded = sketchface_script::load_job(std::path::Path::new(&path), Arc::new(AtomicBool::new(false)))?;
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs)?;
    let fit = registry.fit(&job.fit)?;
    let mut caches = sketchface_pipeline::stages::Caches::default();
    let (regions, still) = sketchface_pipeline::partial::effective_regions(&mut caches, &job, fit.as_ref())?;
    let landmarks = sketchface_pipeline::stages::Landmarks::new(&regions, &still);
    let search = sketchface_pipeline::stages::search_fit(&mut caches, fit.as_ref(), &job, &landmarks)?;
    let lin = search.lin.ok_or("the job's fit gives no affine form")?;
    let (d, shapes) = (&lin.d, lin.d.ncols());
    println!("{path}: {} landmark rows, {shapes} shapes", d.nrows());
    // Per region and shape, the largest delta at the region's landmarks.
    let mut largest: Vec<Vec<f64>> = Vec::new();
    for (k, r) in regions.iter().enumerate() {
        let rows = 3 * landmarks.offsets[k]..3 * (landmarks.offsets[k] + r.chain.vertices.len());
        let per_shape: Vec<f64> = (0..shapes).map(|j| rows.clone().map(|i| d[(i, j)].abs()).fold(0.0, f64::max)).collect();
        let top = per_shape.iter().copied().fold(0.0, f64::max);
        println!(
            "  {}: {} landmarks, shapes with a nonzero delta {}, above 1e-3 of the largest {}",
            r.name,
            r.chain.vertices.len(),
            per_shape.iter().filter(|&&x| x > 0.0).count(),
            per_shape.iter().filter(|&&x| x > 1e-3 * top).count()
        );
        largest.push(per_shape);
    }
    for a in 0..regions.len() {
        for b in a + 1..regions.len() {
            let shared = (0..shapes).filter(|&j| largest[a][j] > 0.0 && largest[b][j] > 0.0).count();
            println!("  {} and {}: {shared} shapes shared", regions[a].name, regions[b].name);
        }
    }
    let h = &lin.h;
    let off = (0..shapes).flat_map(|i| (0..shapes).map(move |j| (i, j))).filter(|&(i, j)| i != j && h[(i, j)] != 0.0).count();
    println!("  F1's Hessian: {off} of {} off-diagonal entries nonzero", shapes * shapes - shapes);
    Ok(())
}
