//! Where and why F2 folds: for one job, each triangle F2 folds against F1
//! with its corners (`*` a landmark) and how far each moved from F1 to the
//! result, its area on the neutral, F1 and the result, whether F1 had
//! already turned it against the neutral (`n0.n1` below 0), how it faces the
//! camera under F1 and the result, and how many rings it lies from the
//! nearest landmark and from the ROI's rim (vertices F2 holds). With
//! `--chains`, first each region's chain: per landmark, how far its target
//! lies from F1, and the gap to the next landmark under F1 and between
//! their targets (a ratio far below the chain's own is a bunched stretch:
//! BENCHMARKS.md, issue 19).
//!
//! `cargo run --release -p sketchface_tools --example fold_detail -- examples/truth-22/job.rhai [--chains] [--curvature] [min_gap=0.7] [repair=8]`
use std::collections::{HashMap, HashSet};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};
use sketchface_pipeline::{Job, Session};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().ok_or("give a job script")?;
    let registry = sketchface::App::default().registry().clone();
    let mut loaded = sketchface_script::load_job(std::path::Path::new(path), Arc::new(AtomicBool::new(false)))?;
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        Ok(Arc::new(sketchface::load_rig(&registry, p, &opts, &NoProgress)?))
    };
    let mut job: Job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs)?;
    for a in &args[1..] {
        if let Some(g) = a.strip_prefix("repair=") {
            job.repair = g.parse()?;
        }
        if let Some(g) = a.strip_prefix("min_gap=") {
            job.min_gap = g.parse()?;
        }
    }
    let r = Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress)?;
    let (p0, p1, p2) = (&job.rig.neutral.positions, &r.f1_positions, &r.positions);
    if args.iter().any(|a| a == "--chains") {
        for (g, reg) in r.regions.iter().zip(&job.regions) {
            let v = &reg.chain.vertices;
            println!("region {} ({} landmarks)", reg.name, v.len());
            let gaps = if reg.chain.closed { v.len() } else { v.len() - 1 };
            for k in 0..v.len() {
                let moved = (g.targets[k] - p1[v[k] as usize]).norm();
                if k < gaps {
                    let k1 = (k + 1) % v.len();
                    let before = (p1[v[k1] as usize] - p1[v[k] as usize]).norm();
                    let after = (g.targets[k1] - g.targets[k]).norm();
                    println!(
                        "  {} target {moved:.3} from F1 | gap to the next: F1 {before:.3}, targets {after:.3} (ratio {:.2})",
                        v[k],
                        after / before
                    );
                } else {
                    println!("  {} target {moved:.3} from F1", v[k]);
                }
            }
        }
    }
    let landmarks: HashSet<u32> = job.regions.iter().flat_map(|g| g.chain.vertices.iter().copied()).collect();
    let topology = job.rig.method_topology();
    let (offsets, adjacent) = topology.vertex_neighbors();
    let in_roi = sketchface_geometry::vertex_mask(topology.vertex_count(), job.roi.as_deref());
    // Rings from `start` to the nearest vertex `goal` accepts (up to 30).
    let rings_to = |start: u32, goal: &dyn Fn(u32) -> bool| -> Option<usize> {
        let mut seen = HashSet::from([start]);
        let mut front = vec![start];
        for ring in 0..30 {
            if front.iter().any(|&v| goal(v)) {
                return Some(ring);
            }
            let mut next = Vec::new();
            for &v in &front {
                for &u in &adjacent[offsets[v as usize] as usize..offsets[v as usize + 1] as usize] {
                    if seen.insert(u) {
                        next.push(u);
                    }
                }
            }
            front = next;
        }
        None
    };
    let forward = job.camera.forward();
    let triangles = job.rig.neutral.topology.triangles();
    let mut by_kind: HashMap<&str, usize> = HashMap::new();
    for &t in &r.distortion.folded {
        let f = triangles[t as usize];
        let normal = |p: &[Vec3]| (p[f[1] as usize] - p[f[0] as usize]).cross(&(p[f[2] as usize] - p[f[0] as usize]));
        let (n0, n1, n2) = (normal(p0), normal(p1), normal(p2));
        let corners: Vec<String> = f
            .iter()
            .map(|&v| format!("{v}{} {:.3}", if landmarks.contains(&v) { "*" } else { "" }, (p2[v as usize] - p1[v as usize]).norm()))
            .collect();
        let kind = if f.iter().all(|v| landmarks.contains(v)) {
            "all corners landmarks"
        } else if n0.dot(&n1) < 0.0 {
            "F1 had turned it against the neutral"
        } else {
            "other"
        };
        *by_kind.entry(kind).or_default() += 1;
        let ring = |goal: &dyn Fn(u32) -> bool| rings_to(f[0], goal).map_or("30+".to_owned(), |r| r.to_string());
        println!(
            "triangle {t}: {} | area neutral {:.5} F1 {:.5} result {:.5} | n0.n1 {:.2} | faces the camera F1 {:.2} result {:.2} | rings to a landmark {}, to the rim {} | {kind}",
            corners.join(", "),
            n0.norm() / 2.0,
            n1.norm() / 2.0,
            n2.norm() / 2.0,
            n0.normalize().dot(&n1.normalize()),
            -n1.normalize().dot(&forward),
            -n2.normalize().dot(&forward),
            ring(&|v| landmarks.contains(&v)),
            ring(&|v| !in_roi[v as usize]),
        );
    }
    if args.iter().any(|a| a == "--curvature") {
        // The vertices whose mean curvature F2 changes most against F1
        // (the smoothness measure's largest), and what F1 changed there.
        let (h0, h1, h2) = (
            sketchface::eval::mean_curvature(topology, p0),
            sketchface::eval::mean_curvature(topology, p1),
            sketchface::eval::mean_curvature(topology, p2),
        );
        let mut rows: Vec<(f64, u32)> = (0..p0.len() as u32)
            .filter(|&v| in_roi[v as usize] && !landmarks.contains(&v))
            .map(|v| ((h2[v as usize] - h1[v as usize]).abs(), v))
            .filter(|(d, _)| d.is_finite())
            .collect();
        rows.sort_by(|a, b| b.0.total_cmp(&a.0));
        for &(d, v) in rows.iter().take(12) {
            let vu = v as usize;
            let ring1 = &adjacent[offsets[vu] as usize..offsets[vu + 1] as usize];
            let moves: Vec<f64> = ring1.iter().map(|&u| (p2[u as usize] - p1[u as usize]).norm()).collect();
            println!(
                "vertex {v}: |dH| F2 {d:.2} (F1 {:.2}) H {:.1} | moved F1 {:.3} F2 {:.3} (its ring {:.3}..{:.3}) | rings to a landmark {}, to the rim {}",
                (h1[vu] - h0[vu]).abs(),
                h1[vu],
                (p1[vu] - p0[vu]).norm(),
                (p2[vu] - p1[vu]).norm(),
                moves.iter().copied().fold(f64::INFINITY, f64::min),
                moves.iter().copied().fold(0.0, f64::max),
                rings_to(v, &|u| landmarks.contains(&u)).map_or("30+".to_owned(), |r| r.to_string()),
                rings_to(v, &|u| !in_roi[u as usize]).map_or("30+".to_owned(), |r| r.to_string()),
            );
        }
    }
    let mut kinds: Vec<_> = by_kind.into_iter().collect();
    kinds.sort();
    println!("{} folded: {kinds:?}", r.distortion.folded.len());
    Ok(())
}
