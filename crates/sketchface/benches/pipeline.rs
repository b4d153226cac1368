//! The ICT five-region job (examples/ict-surprised): cold (load the rig,
//! prepare, solve) once, then warm runs with one stroke changed (the lifting
//! BVH and the F2 factorisation reused): the last region's stroke, then the
//! first's (the mouth: every region searched again); then previews of the
//! mouth (its stroke moved, the others held).
//! `cargo bench -p sketchface --bench pipeline`.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

fn bench(c: &mut Criterion) {
    let job_path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/ict-surprised/job.rhai");
    let t = Instant::now();
    let mut loaded = sketchface_script::load_job(&job_path, Arc::new(AtomicBool::new(false))).unwrap();
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    let Ok(job) = sketchface_script::build_job(&mut loaded, &registry, &mut rigs) else {
        eprintln!("ICT-FaceKit not found: set SKETCHFACE_ICT_DIR");
        return;
    };
    let t_load = t.elapsed();
    let mut session = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone());
    let t = Instant::now();
    let cold = session.run(&job, &NoProgress).unwrap();
    let t_cold = t.elapsed();
    eprintln!(
        "cold: script + rig load {t_load:?}, first run {t_cold:?} (lift {:.1} ms, correspond {:.1}, F1 {:.1}, F2 prepare {:.1}, F2 solve {:.1})",
        cold.timings.lift_ms, cold.timings.correspond_ms, cold.timings.f1_ms, cold.timings.f2_prepare_ms, cold.timings.f2_solve_ms
    );
    let mut warm = job.clone();
    // The last region's stroke edited: the first pass's searches of the
    // regions before it are the problems they were (kept, not searched).
    let last = warm.regions.len() - 1;
    let r = edits(c, &mut session, &mut warm, last, "warm run, the last region's stroke changed");
    eprintln!(
        "last region edited, breakdown: lift {:.2} ms, correspond {:.2}, F1 {:.2}, F2 solve {:.2}, metrics {:.2}, total {:.1}",
        r.timings.lift_ms, r.timings.correspond_ms, r.timings.f1_ms, r.timings.f2_solve_ms, r.timings.metrics_ms, r.timings.total_ms
    );
    let r = edits(c, &mut session, &mut warm, 0, "warm run, one stroke changed");
    eprintln!(
        "warm breakdown: lift {:.2} ms, correspond {:.2}, F1 {:.2}, F2 prepare (cached: {}) {:.3}, F2 solve {:.2}, metrics {:.2}, total {:.1}",
        r.timings.lift_ms,
        r.timings.correspond_ms,
        r.timings.f1_ms,
        r.f2_cached,
        r.timings.f2_prepare_ms,
        r.timings.f2_solve_ms,
        r.timings.metrics_ms,
        r.timings.total_ms
    );
    // A preview while the mouth's stroke is dragged: only the mouth is
    // searched, from the held search's answer; the others are held.
    let held = r.search.clone().expect("a held search");
    warm.preview_of = Some((warm.regions[0].name.clone(), held));
    let r = edits(c, &mut session, &mut warm, 0, "preview of the mouth, its stroke moved");
    eprintln!(
        "preview breakdown: lift {:.2} ms, correspond {:.2}, F1 {:.2}, F2 solve {:.2}, metrics {:.2}, total {:.1}",
        r.timings.lift_ms, r.timings.correspond_ms, r.timings.f1_ms, r.timings.f2_solve_ms, r.timings.metrics_ms, r.timings.total_ms
    );
}

/// Benchmarks runs of `job` with region `region`'s stroke moved half a
/// pixel up and down each time; returns one more such run's result.
fn edits(
    c: &mut Criterion,
    session: &mut sketchface_pipeline::Session,
    job: &mut sketchface_pipeline::Job,
    region: usize,
    name: &str,
) -> sketchface_pipeline::JobResult {
    let mut k = 0usize;
    let mut g = c.benchmark_group("ict five-region job");
    g.sample_size(20);
    g.bench_function(name, |b| {
        b.iter(|| {
            k += 1;
            for p in &mut job.regions[region].stroke.points {
                p.y += if k.is_multiple_of(2) { 0.5 } else { -0.5 };
            }
            session.run(job, &NoProgress).unwrap()
        })
    });
    g.finish();
    // One more edit of the same kind (not a rerun of the last one, whose
    // first-pass searches are all kept).
    k += 1;
    for p in &mut job.regions[region].stroke.points {
        p.y += if k.is_multiple_of(2) { 0.5 } else { -0.5 };
    }
    session.run(job, &NoProgress).unwrap()
}

criterion_group!(benches, bench);
criterion_main!(benches);
