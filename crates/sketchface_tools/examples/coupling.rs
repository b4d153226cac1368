//! temporary: how the regions' F1 problems couple (shapes shared).
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use sketchface::core::progress::NoProgress;
use sketchface::core::RigReadOptions;

fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "examples/ict-surprised/job.rhai".into());
    let mut loaded = sketchface_script::load_job(std::path::Path::new(&path), Arc::new(AtomicBool::new(false))).unwrap();
    let registry = sketchface::default_registry();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap();
    let fit = registry.fit(&job.fit).unwrap();
    let (eff, still) = sketchface_pipeline::partial::effective_regions(&job, fit.as_ref()).unwrap();
    let lm = sketchface_pipeline::stages::Landmarks::new(&eff, &still);
    let mut caches = sketchface_pipeline::stages::Caches::default();
    let sf = sketchface_pipeline::stages::search_fit(&mut caches, fit.as_ref(), &job, &lm).unwrap();
    let lin = sf.lin.unwrap();
    let d = &lin.d;
    let ns = d.ncols();
    println!("{} landmark rows, {} shapes, still {}", d.nrows(), ns, still.len());
    let mut sets = Vec::new();
    for (k, r) in eff.iter().enumerate() {
        let o = lm.offsets[k];
        let rows = 3 * o..3 * (o + r.chain.vertices.len());
        let maxd = rows.clone().flat_map(|i| (0..ns).map(move |j| (i, j))).map(|(i, j)| d[(i, j)].abs()).fold(0.0, f64::max);
        let mut s = vec![0.0f64; ns];
        for i in rows.clone() { for j in 0..ns { s[j] = s[j].max(d[(i, j)].abs()); } }
        let nz = s.iter().filter(|&&x| x > 0.0).count();
        let big = s.iter().filter(|&&x| x > 1e-3 * maxd).count();
        println!("{}: {} landmarks, shapes nonzero {}, > 1e-3 max {}", r.name, r.chain.vertices.len(), nz, big);
        sets.push(s);
    }
    // H off-diagonal structure between regions' shape sets
    let h = &lin.h;
    let hmax = h.iter().map(|x| x.abs()).fold(0.0, f64::max);
    let offd = (0..ns).flat_map(|i| (0..ns).map(move |j| (i, j))).filter(|&(i, j)| i != j && h[(i, j)].abs() > 0.0).count();
    println!("H: {} of {} off-diagonal nonzero; max {}", offd, ns * ns - ns, hmax);
    for a in 0..eff.len() { for b in a+1..eff.len() {
        let shared = (0..ns).filter(|&j| sets[a][j] > 0.0 && sets[b][j] > 0.0).count();
        println!("{} ~ {}: {} shapes shared", eff[a].name, eff[b].name, shared);
    }}
}
