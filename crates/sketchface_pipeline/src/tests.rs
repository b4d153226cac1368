use std::sync::Arc;

use sketchface_core::progress::NoProgress;
use sketchface_core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy};

use super::*;

fn registry() -> Registry {
    let mut r = Registry::new();
    r.add_plugin(sketchface_correspond_fast::plugin);
    r.add_plugin(sketchface_correspond_exhaustive::plugin);
    r.add_plugin(sketchface_correspond_refine::plugin);
    r.add_plugin(sketchface_deform_lse::plugin);
    r.add_plugin(sketchface_deform_dmb::plugin);
    r
}

#[test]
fn the_demo_lands_every_landmark_on_its_stroke_and_beats_f1_alone() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let mut session = Session::new(registry());
    let r = session.run(&job, &NoProgress).unwrap();
    assert_eq!(r.regions.len(), 5);
    for reg in &r.regions {
        let n = job.regions.iter().find(|j| j.name == reg.name).unwrap().chain.vertices.len() as f64;
        // Every landmark within 0.5 px of its stroke point.
        assert!((reg.result.landmark_sq_px / n).sqrt() < 0.5 && reg.result.landmark_sq_px < 0.25 * n, "{}: {:?}", reg.name, reg.result);
        assert!(reg.result.chain_to_stroke_mean_px < 1.0, "{}: {:?}", reg.name, reg.result);
    }
    let mouth = r.regions.iter().find(|x| x.name == "mouth").unwrap();
    assert!(
        mouth.result.landmark_sq_px * 100.0 < mouth.f1.landmark_sq_px,
        "F1+F2 far below F1 alone on the exaggerated mouth: {:?} vs {:?}",
        mouth.result,
        mouth.f1
    );
    assert!(r.distortion.flipped_triangles <= 2 && r.distortion.mean_relative_edge_change < 0.1, "{:?}", r.distortion);
    assert!(!r.f2_cached);
    // A second run with one stroke changed reuses the factorisation.
    let mut job2 = job.clone();
    for p in &mut job2.regions[0].stroke.points {
        p.y -= 3.0;
    }
    let r2 = session.run(&job2, &NoProgress).unwrap();
    assert!(r2.f2_cached);
    // With the expression known, the report measures the face against it:
    // the truth itself has no error, and the neutral the truth's own.
    let mut known = job.clone();
    known.truth = Some(r.weights.clone());
    let e = report::face_errors(&known, &r).unwrap();
    assert!(e[1] < 1e-12, "F1 against its own weights: {}", e[1]);
    let truth_pos = rig.evaluate(&r.weights);
    let neutral_err = sketchface_eval::error_3d(&rig.neutral.positions, &truth_pos, known.roi.as_deref()).0;
    assert!((e[0] - neutral_err).abs() < 1e-12 && e[0] > 0.0);
    assert!(report::face_errors(&job, &r).is_none(), "no truth, no face error");
}

#[test]
fn bad_jobs_are_explained() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let mut session = Session::new(registry());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let mut dup = job.clone();
    dup.regions[1].name = dup.regions[0].name.clone();
    assert!(session.run(&dup, &NoProgress).err().unwrap().to_string().contains("two regions are named"));
    let mut off = job.clone();
    for p in &mut off.regions[0].stroke.points {
        p.x = 3.0 + p.x * 0.01;
        p.y = 3.0 + p.y * 0.01;
    }
    let e = session.run(&off, &NoProgress).err().unwrap().to_string();
    assert!(e.contains(&format!("region `{}`", off.regions[0].name)) && e.contains("over the face"), "{e}");
    let mut strategy = job.clone();
    strategy.strategy = "correspond.magic".into();
    assert!(session.run(&strategy, &NoProgress).err().unwrap().to_string().contains("unknown correspondence strategy"));
    // Found by fuzzing job scripts: `samples: 4294967295` asked for 64 GB
    // and aborted the process; it is an error naming the bound.
    let mut huge = job.clone();
    huge.samples = u32::MAX as usize;
    let e = session.run(&huge, &NoProgress).err().unwrap().to_string();
    assert!(e.contains("4294967295 samples per stroke") && e.contains(&format!("4 to {MAX_SAMPLES}")), "{e}");
    let mut empty = job;
    empty.regions.clear();
    assert!(session.run(&empty, &NoProgress).err().unwrap().to_string().contains("no regions"));
}

#[test]
fn the_builtin_job_gives_the_same_result_at_any_scale_and_place() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let base = Session::new(registry()).run(&job, &NoProgress).unwrap();
    let size = rig.face_size();
    for (factor, shift) in [(0.01, Vec3::new(0.3, -1.2, 0.5)), (1.0, Vec3::new(7.0, 3.0, -2.0)), (100.0, Vec3::new(-40.0, 900.0, 25.0))] {
        let moved = job.transformed(factor, shift).unwrap();
        assert!((moved.rig.length_scale() / rig.length_scale() - factor).abs() < 1e-6 * factor);
        let r = Session::new(registry()).run(&moved, &NoProgress).unwrap();
        testing::assert_same_up_to_scale(&base, &r, factor, shift, size);
    }
}

/// `correspond.fast`, counting its searches.
struct Counted(std::sync::atomic::AtomicUsize);

impl sketchface_core::CorrespondenceStrategy for Counted {
    fn id(&self) -> &'static str {
        "correspond.counted"
    }

    fn description(&self) -> &'static str {
        "correspond.fast, counting its searches (test)"
    }

    fn correspond(&self, problem: &sketchface_core::CorrespondenceProblem<'_>) -> Result<sketchface_core::Correspondence> {
        self.0.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        sketchface_core::CorrespondenceStrategy::correspond(&sketchface_correspond_fast::Fast, problem)
    }
}

#[test]
fn a_second_search_runs_only_where_the_held_targets_moved() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let counted = Arc::new(Counted(std::sync::atomic::AtomicUsize::new(0)));
    let mut reg = registry();
    reg.register_correspondence(counted.clone());
    let mut session = Session::new(reg);
    let mut job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    job.strategy = "correspond.counted".into();
    // Five regions: searched again where the others' targets moved
    // between (all but the last, whose held targets can come back the same).
    let five = session.run(&job, &NoProgress).unwrap();
    let searches = counted.0.swap(0, std::sync::atomic::Ordering::SeqCst);
    assert!((9..=10).contains(&searches), "{searches} searches");
    // One region: its second search would hold the same targets.
    let mut one = job.clone();
    one.regions.truncate(1);
    let single = session.run(&one, &NoProgress).unwrap();
    assert_eq!(counted.0.swap(0, std::sync::atomic::Ordering::SeqCst), 1);
    assert!(single.regions[0].result.landmark_sq_px < 0.25 * one.regions[0].chain.vertices.len() as f64);
    assert_eq!(five.regions.len(), 5);
}

#[test]
fn folds_are_named_by_region() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let mut r = Session::new(registry()).run(&job, &NoProgress).unwrap();
    // Say F2 folded the triangle at the mouth's first landmark and two at
    // the left brow's: the warning names both regions with their counts.
    let tris = rig.neutral.topology.triangles();
    let at = |v: u32| tris.iter().position(|t| t.contains(&v)).unwrap() as u32;
    let mouth = job.regions.iter().find(|g| g.name == "mouth").unwrap().chain.vertices[0];
    let brow = &job.regions.iter().find(|g| g.name == "brow_l").unwrap().chain.vertices;
    let (b0, b1) = (at(brow[1]), tris.iter().rposition(|t| t.contains(&brow[2])).unwrap() as u32);
    assert_ne!(b0, b1);
    r.distortion.folded = vec![at(mouth), b0, b1];
    r.distortion.flipped_triangles = 3;
    // In the job's region order.
    let mut by = r.folds_by_region(&job);
    let order = |n: &str| job.regions.iter().position(|g| g.name == n).unwrap();
    assert!(by.windows(2).all(|w| order(&w[0].0) < order(&w[1].0)));
    by.sort();
    assert_eq!(by, vec![("brow_l".to_owned(), 2), ("mouth".to_owned(), 1)]);
    let w = r.fold_warning(&job).unwrap();
    assert!(w.contains("folded 3 triangles") && w.contains("1 near mouth") && w.contains("2 near brow_l"), "{w}");
    // Without folds, no warning.
    r.distortion.folded.clear();
    assert!(r.fold_warning(&job).is_none());
}

/// A fit the registry hands the pipeline: `fit.dmb` underneath, its affine
/// form hidden (so every candidate is fitted exactly), counting what it was
/// prepared for.
struct Exact {
    prepared: std::sync::Mutex<Vec<&'static str>>,
}

impl sketchface_core::Fit for Exact {
    fn id(&self) -> &'static str {
        "test.exact"
    }
    fn description(&self) -> &'static str {
        "fit.dmb without its affine form"
    }
    fn params(&self) -> &[sketchface_core::ParamSpec] {
        sketchface_core::Fit::params(&sketchface_deform_dmb::DmbFit)
    }
    fn prepare(&self, setup: &sketchface_core::FitSetup<'_>) -> Result<Box<dyn sketchface_core::PreparedFit>> {
        use sketchface_core::FitTargets;
        let kind = match setup.targets {
            FitTargets::Points => "points",
            FitTargets::Rays { .. } => "rays",
            FitTargets::Maps(_) => "maps",
        };
        self.prepared.lock().unwrap().push(kind);
        Ok(Box::new(Hidden(sketchface_core::Fit::prepare(&sketchface_deform_dmb::DmbFit, setup)?)))
    }
}

struct Hidden(Box<dyn sketchface_core::PreparedFit>);

impl sketchface_core::PreparedFit for Hidden {
    fn landmark_count(&self) -> usize {
        self.0.landmark_count()
    }
    fn solve(&self, targets: &[Vec3], start: Option<&[f64]>) -> Result<Vec<f64>> {
        self.0.solve(targets, start)
    }
    fn landmark_positions(&self, weights: &[f64]) -> Vec<Vec3> {
        self.0.landmark_positions(weights)
    }
}

#[test]
fn the_fit_comes_from_the_registry_for_the_search_and_for_f1() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let exact = Arc::new(Exact { prepared: std::sync::Mutex::new(Vec::new()) });
    let mut r = registry();
    r.register_fit(exact.clone());
    let mut session = Session::new(r);
    // Two regions (one searched with the other held), searched exhaustively.
    let mut job = job;
    job.regions.truncate(2);
    job.strategy = "correspond.exhaustive".into();
    let default = session.run(&job, &NoProgress).unwrap();
    assert!(exact.prepared.lock().unwrap().is_empty(), "the default job uses fit.dmb");
    let mut own = job.clone();
    own.fit = "test.exact".into();
    let got = session.run(&own, &NoProgress).unwrap();
    // The search on the image plane, then F1 on the rays.
    assert_eq!(*exact.prepared.lock().unwrap(), ["maps", "rays"]);
    // Each is prepared once and kept: the same job again prepares nothing;
    // a stroke moved asks for new rays only (the search's fit is the same).
    session.run(&own, &NoProgress).unwrap();
    assert_eq!(*exact.prepared.lock().unwrap(), ["maps", "rays"], "a run again prepared F1 again");
    let mut moved = own.clone();
    moved.regions[0].stroke.points.iter_mut().for_each(|p| p.y += 2.0);
    session.run(&moved, &NoProgress).unwrap();
    assert_eq!(*exact.prepared.lock().unwrap(), ["maps", "rays", "rays"]);
    // The exhaustive search fits every candidate exactly either way: the
    // same answer, with or without the affine form.
    let dw = default.weights.iter().zip(&got.weights).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert_eq!(default.weights.len(), got.weights.len());
    assert!(dw < 1e-7, "weights differ by {dw}");
    // The fast search bounds candidates with the affine form: without it,
    // a clear error that names the strategies that need none.
    own.strategy = "correspond.fast".into();
    let e = session.run(&own, &NoProgress).err().unwrap().to_string();
    assert!(e.contains("no affine form") && e.contains("correspond.exhaustive"), "{e}");
    // F1's parameters reach it: a stiffer prior moves the weights.
    own.strategy = job.strategy.clone();
    own.f1_params = own.f1_params.clone().with("alpha", sketchface_core::ParamValue::Number(10.0));
    let stiff = session.run(&own, &NoProgress).unwrap();
    let dw = default.weights.iter().zip(&stiff.weights).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(dw > 1e-3, "alpha 10 changed nothing");
    // An unknown fit names the known ones.
    own.fit = "fit.magic".into();
    let e = session.run(&own, &NoProgress).err().unwrap().to_string();
    assert!(e.contains("unknown landmark fit `fit.magic`") && e.contains("fit.dmb") && e.contains("test.exact"), "{e}");
}

#[test]
fn regions_in_parallel_search_each_against_the_last_pass() {
    // The demo's five regions with `regions_jacobi`: each pass runs every
    // region against the previous pass's targets. Its first pass is then
    // what each region finds alone against the neutral, so a one-region job
    // gives the same answer either way; on five regions the landmarks still
    // land on their strokes, with an energy near the in-turn one.
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let mut session = Session::new(registry());
    let in_turn = session.run(&job, &NoProgress).unwrap();
    let parallel = session.run(&Job { regions_jacobi: true, ..job.clone() }, &NoProgress).unwrap();
    let energy = |r: &JobResult| r.regions.iter().map(|g| g.correspondence_energy).sum::<f64>();
    for reg in &parallel.regions {
        let n = job.regions.iter().find(|j| j.name == reg.name).unwrap().chain.vertices.len() as f64;
        assert!(reg.result.landmark_sq_px < 0.25 * n, "{}: {:?}", reg.name, reg.result);
    }
    assert!((energy(&parallel) - energy(&in_turn)).abs() <= 0.05 * energy(&in_turn), "{} vs {}", energy(&parallel), energy(&in_turn));
    let one = Job { regions: job.regions[..1].to_vec(), ..job.clone() };
    let a = session.run(&one, &NoProgress).unwrap();
    let b = session.run(&Job { regions_jacobi: true, ..one }, &NoProgress).unwrap();
    assert_eq!(a.regions[0].targets, b.regions[0].targets);
    assert_eq!(a.weights, b.weights);
}

#[test]
fn a_preview_searches_only_the_drawn_region_and_holds_the_others() {
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    let mut session = Session::new(registry());
    let full = session.run(&job, &NoProgress).unwrap();
    let held = full.search.clone().unwrap();
    // The mouth redrawn 3 px higher, previewed with the others held.
    let mut drawn = job.clone();
    for p in &mut drawn.regions[0].stroke.points {
        p.y -= 3.0;
    }
    let name = drawn.regions[0].name.clone();
    let preview = session.run(&Job { preview_of: Some((name.clone(), Arc::clone(&held))), ..drawn.clone() }, &NoProgress).unwrap();
    let search = preview.search.clone().unwrap();
    for (k, r) in drawn.regions.iter().enumerate() {
        if r.name == name {
            assert_ne!(search.found[k], held.found[k], "the drawn region is searched again");
        } else {
            assert_eq!(search.found[k], held.found[k], "{} is held", r.name);
        }
    }
    // The landmarks still land on the strokes (F1 and F2 run as always).
    for reg in &preview.regions {
        let n = drawn.regions.iter().find(|j| j.name == reg.name).unwrap().chain.vertices.len() as f64;
        assert!(reg.result.landmark_sq_px < 0.25 * n, "{}: {:?}", reg.name, reg.result);
    }
    // A held search for other regions is ignored: the whole search runs.
    let other = Job { preview_of: Some((name, held)), regions: drawn.regions[..2].to_vec(), ..drawn.clone() };
    let a = session.run(&other, &NoProgress).unwrap();
    let b = session.run(&Job { preview_of: None, ..other }, &NoProgress).unwrap();
    assert_eq!(a.weights, b.weights);
    // And the released stroke runs the whole job, as `run` does.
    let released = session.run(&drawn, &NoProgress).unwrap();
    let fresh = Session::new(registry()).run(&drawn, &NoProgress).unwrap();
    assert_eq!(released.weights, fresh.weights);
    assert_eq!(released.positions, fresh.positions);
}

/// `correspond.fast`, counting its searches from scratch.
struct CountingFast {
    scratch: std::sync::atomic::AtomicUsize,
}

impl CorrespondenceStrategy for CountingFast {
    fn id(&self) -> &'static str {
        "test.counting_fast"
    }
    fn description(&self) -> &'static str {
        "correspond.fast, counting its searches from scratch"
    }
    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        sketchface_correspond_fast::PARAMS
    }
    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        self.scratch.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        sketchface_correspond_fast::Fast.correspond(problem)
    }
    fn correspond_again(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> Result<Correspondence> {
        sketchface_correspond_fast::Fast.correspond_again(problem, previous)
    }
}

#[test]
fn an_edit_searches_again_only_from_the_region_it_changed() {
    // The demo's five regions. The first pass searches the regions in turn,
    // each against the neutral for the regions after it: after an edit of
    // the fourth region's stroke, the first three regions' first searches
    // are the problems they were and are not searched again; the result
    // equals a fresh session's, bit for bit.
    use std::sync::atomic::Ordering;
    let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
    let mut job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
    job.strategy = "test.counting_fast".into();
    let counting = Arc::new(CountingFast { scratch: 0.into() });
    let mut reg = registry();
    reg.register_correspondence(counting.clone());
    let mut session = Session::new(reg);
    session.run(&job, &NoProgress).unwrap();
    assert_eq!(counting.scratch.load(Ordering::Relaxed), 5);
    // Unchanged: nothing is searched from scratch.
    session.run(&job, &NoProgress).unwrap();
    assert_eq!(counting.scratch.load(Ordering::Relaxed), 5);
    let edited = 3;
    assert!(job.regions.len() == 5);
    for p in &mut job.regions[edited].stroke.points {
        p.y -= 1.5;
    }
    let r = session.run(&job, &NoProgress).unwrap();
    assert_eq!(counting.scratch.load(Ordering::Relaxed), 5 + (5 - edited));
    let mut fresh_registry = registry();
    fresh_registry.register_correspondence(Arc::new(CountingFast { scratch: 0.into() }));
    let fresh = Session::new(fresh_registry).run(&job, &NoProgress).unwrap();
    assert_eq!(r.weights, fresh.weights);
    assert_eq!(r.positions, fresh.positions);
    for (a, b) in r.regions.iter().zip(&fresh.regions) {
        assert_eq!(a.targets, b.targets, "{}", a.name);
    }
}

/// `correspond.fast` whose answer also depends, a little, on every held
/// target (its first target moved by a millionth of the sum of `g0`): any
/// guess that a region's answer stays as it was when another region moved
/// is wrong.
struct Nudged;

impl CorrespondenceStrategy for Nudged {
    fn id(&self) -> &'static str {
        "test.nudged"
    }
    fn description(&self) -> &'static str {
        "correspond.fast, its answer nudged by the held targets"
    }
    fn params(&self) -> &'static [sketchface_core::ParamSpec] {
        sketchface_correspond_fast::PARAMS
    }
    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> Result<Correspondence> {
        nudge(problem, sketchface_correspond_fast::Fast.correspond(problem)?)
    }
    fn correspond_again(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> Result<Correspondence> {
        nudge(problem, sketchface_correspond_fast::Fast.correspond_again(problem, previous)?)
    }
}

fn nudge(problem: &CorrespondenceProblem<'_>, mut c: Correspondence) -> Result<Correspondence> {
    let g0 = problem.fit.linear().map_or(0.0, |l| l.g0.sum());
    c.targets[0].x += 1e-6 * g0;
    Ok(c)
}

#[test]
fn speculative_passes_give_the_answers_of_regions_in_turn() {
    // The demo's five regions, edited again and again (each stroke in
    // turn, moved and bent by different amounts), in a session whose
    // passes run regions speculatively and one whose regions go strictly
    // in turn: every result equal bit for bit. With `correspond.fast` the
    // guesses hold; with a strategy whose answers move with every held
    // target they are wrong, searched again, and the results still equal.
    for strategy in ["correspond.fast", "test.nudged"] {
        let rig = Arc::new(sketchface_rig_builtin::builtin_rig().unwrap());
        let mut job = demo::demo_job(Arc::clone(&rig), sketchface_rig_builtin::builtin_camera());
        job.strategy = strategy.into();
        let session = || {
            let mut reg = registry();
            reg.register_correspondence(Arc::new(Nudged));
            Session::new(reg)
        };
        let mut speculative = session();
        speculative.set_speculative(true);
        let mut in_turn = session();
        for edit in 0..12usize {
            let k = (edit * 3) % job.regions.len();
            let n = job.regions[k].stroke.points.len() as f64;
            for (i, p) in job.regions[k].stroke.points.iter_mut().enumerate() {
                let t = i as f64 / n;
                p.y += [4.0, -6.5, 2.5][edit % 3] * (std::f64::consts::PI * t).sin();
                p.x += [1.5, -0.5, 0.0, 3.0][edit % 4];
            }
            let a = speculative.run(&job, &NoProgress).unwrap();
            let b = in_turn.run(&job, &NoProgress).unwrap();
            assert_eq!(a.weights, b.weights, "{strategy}, edit {edit}");
            assert_eq!(a.positions, b.positions, "{strategy}, edit {edit}");
            for (x, y) in a.regions.iter().zip(&b.regions) {
                assert_eq!(x.targets, y.targets, "{strategy}, edit {edit}: {}", x.name);
            }
        }
        let s = speculative.speculation();
        if strategy == "test.nudged" {
            assert!(s.wasted > 0, "{strategy}: {s:?}");
        } else {
            assert!(s.taken > 0, "{strategy}: {s:?}");
        }
        assert_eq!(in_turn.speculation(), Speculation::default());
    }
}
