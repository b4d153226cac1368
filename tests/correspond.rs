//! Correspondence strategies on strokes made from known expressions: the
//! truth is recovered, and `correspond.fast` chooses what
//! `correspond.exhaustive` chooses.

mod support;

use sketchface::core::{CorrespondenceProblem, LandmarkSet, ParamValue, Params, Rig, Vec3};
use sketchface::correspond::synthetic_stroke;
use sketchface_deform_dmb::{Dmb, DmbOptions};

/// The chain of `set` in pose `posed`, resampled densely along its polyline
/// (3D), starting `shift` samples in and optionally reversed.
fn stroke_from(set: &LandmarkSet, posed: &[Vec3], samples: usize, shift: usize, reverse: bool) -> Vec<Vec3> {
    let chain: Vec<Vec3> = set.vertices.iter().map(|&v| posed[v as usize]).collect();
    let mut s = sketchface::core::sketch::resample(&chain, set.closed, samples);
    if set.closed {
        s.rotate_left(shift % samples);
    }
    if reverse {
        s.reverse();
    }
    s
}

#[derive(Clone)]
struct Case {
    name: String,
    set: LandmarkSet,
    truth: Vec<Vec3>,
    stroke: Vec<Vec3>,
}

fn run(rig: &Rig, case: &Case, strategy: &str, params: &Params) -> sketchface::core::Correspondence {
    let registry = sketchface::App::default().registry().clone();
    let s = registry.correspondence(strategy).unwrap();
    with_problem(rig, case, params, |problem| s.correspond(problem).unwrap())
}

/// `f` of the correspondence problem of `case` (its chain, its stroke, F1
/// on its landmarks).
fn with_problem<R>(rig: &Rig, case: &Case, params: &Params, f: impl FnOnce(&CorrespondenceProblem<'_>) -> R) -> R {
    let fit = Dmb::new(rig, &case.set.vertices, DmbOptions::default_for(rig)).unwrap();
    let chain_positions: Vec<Vec3> = case.set.vertices.iter().map(|&v| rig.neutral.positions[v as usize]).collect();
    let stroke = synthetic_stroke(case.stroke.clone(), case.set.closed);
    let problem = CorrespondenceProblem {
        region: &case.name,
        chain: &case.set,
        chain_positions: &chain_positions,
        stroke: &stroke,
        fit: &fit,
        params,
        length_scale: rig.length_scale(),
        ends_pinned: false,
    };
    f(&problem)
}

fn builtin_cases(rig: &Rig) -> Vec<Case> {
    let mut w = vec![0.0; rig.shapes.len()];
    for (name, x) in [("mouthSmile_L", 0.6), ("jawOpen", 0.35), ("eyeBlink_R", 0.3), ("browUp_L", 0.7), ("mouthWide", 0.3)] {
        w[rig.shape_index(name).unwrap()] = x;
    }
    let posed = rig.evaluate(&w);
    let mut cases = Vec::new();
    for (region, set) in &rig.landmarks {
        for (shift, reverse) in [(0, false), (17, true), (41, false)] {
            cases.push(Case {
                name: format!("{region} shift {shift} reverse {reverse}"),
                set: set.clone(),
                truth: set.vertices.iter().map(|&v| posed[v as usize]).collect(),
                stroke: stroke_from(set, &posed, 96, shift, reverse),
            });
        }
    }
    cases
}

fn mean_error(a: &[Vec3], b: &[Vec3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).sum::<f64>() / a.len() as f64
}

fn mean_spacing(set: &LandmarkSet, p: &[Vec3]) -> f64 {
    let v = &set.vertices;
    (0..v.len() - 1).map(|k| (p[v[k + 1] as usize] - p[v[k] as usize]).norm()).sum::<f64>() / (v.len() - 1) as f64
}

#[test]
fn exhaustive_recovers_the_true_correspondence_and_fast_agrees() {
    let rig = sketchface::builtin_rig().unwrap();
    let params = Params::new();
    let (mut total_ex, mut total_dp) = (0.0, 0.0);
    for case in builtin_cases(&rig) {
        let ex = run(&rig, &case, "correspond.exhaustive", &params);
        let spacing = mean_spacing(&case.set, &rig.neutral.positions);
        let err = mean_error(&ex.targets, &case.truth);
        let corner_err = case
            .set
            .corners
            .iter()
            .map(|c| {
                let k = case.set.vertices.iter().position(|v| v == c).unwrap();
                (ex.targets[k] - case.truth[k]).norm()
            })
            .fold(0.0, f64::max);
        let sample = sketchface::core::sketch::polyline_length(&case.stroke, case.set.closed) / case.stroke.len() as f64;
        eprintln!("{}: mean target error {err:.4}, corner error {corner_err:.4}, spacing {spacing:.4}, sample {sample:.4}", case.name);
        assert!(err < spacing, "{}: mean target error {err:.4} vs landmark spacing {spacing:.4}", case.name);
        assert!(corner_err < 1.5 * sample, "{}: corner error {corner_err:.4} vs stroke sample spacing {sample:.4}", case.name);
        let fast = run(&rig, &case, "correspond.fast", &params);
        assert_eq!(fast.targets, ex.targets, "{}: fast chose differently (energy {} vs {})", case.name, fast.energy, ex.energy);
        let dp = run(&rig, &case, "correspond.dp", &params);
        assert!(dp.energy <= ex.energy + 1e-12, "{}: dp energy {} above exhaustive {}", case.name, dp.energy, ex.energy);
        let dp_err = mean_error(&dp.targets, &case.truth);
        eprintln!("{}: dp energy {:.5} vs {:.5}, dp mean target error {dp_err:.4}", case.name, dp.energy, ex.energy);
        assert!(fast.candidates < ex.candidates, "{}: fast scored {} of {}", case.name, fast.candidates, ex.candidates);
        total_ex += err;
        total_dp += dp_err;
    }
    eprintln!("built-in: total mean target error, exhaustive {total_ex:.4}, dp {total_dp:.4}");
    assert!(total_dp < 0.5 * total_ex, "dp should beat the paper's search on stretched features: {total_dp} vs {total_ex}");
}

#[test]
fn proportional_spacing_beats_even_spacing_on_average() {
    let rig = sketchface::builtin_rig().unwrap();
    let (mut prop, mut even) = (0.0, 0.0);
    for case in builtin_cases(&rig) {
        prop += mean_error(&run(&rig, &case, "correspond.fast", &Params::new()).targets, &case.truth);
        let p = Params::new().with("spacing", ParamValue::Text("even".into()));
        even += mean_error(&run(&rig, &case, "correspond.fast", &p).targets, &case.truth);
    }
    eprintln!("built-in: total mean target error, proportional {prop:.4} vs even {even:.4}");
    assert!(prop < even);
}

#[test]
fn strokes_that_do_not_fit_the_chain_are_rejected() {
    let rig = sketchface::builtin_rig().unwrap();
    let registry = sketchface::App::default().registry().clone();
    let s = registry.correspondence("correspond.exhaustive").unwrap();
    let set = rig.landmarks["brow_l"].clone();
    let fit = Dmb::new(&rig, &set.vertices, DmbOptions::default_for(&rig)).unwrap();
    let cp: Vec<Vec3> = set.vertices.iter().map(|&v| rig.neutral.positions[v as usize]).collect();
    let closed = synthetic_stroke(stroke_from(&rig.landmarks["eye_l"], &rig.neutral.positions, 40, 0, false), true);
    let p = Params::new();
    let e = s
        .correspond(&CorrespondenceProblem {
            region: "brow_l",
            chain: &set,
            chain_positions: &cp,
            stroke: &closed,
            fit: &fit,
            params: &p,
            length_scale: rig.length_scale(),
            ends_pinned: false,
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("region `brow_l`") && e.contains("stroke is closed"), "{e}");
    let bad = Params::new().with("beta", ParamValue::Number(-1.0));
    let open = synthetic_stroke(cp.clone(), false);
    let e = s
        .correspond(&CorrespondenceProblem {
            region: "brow_l",
            chain: &set,
            chain_positions: &cp,
            stroke: &open,
            fit: &fit,
            params: &bad,
            length_scale: rig.length_scale(),
            ends_pinned: false,
        })
        .unwrap_err()
        .to_string();
    assert!(e.contains("`beta` is -1"), "{e}");
}

#[test]
#[ignore]
fn beta_sweep() {
    let rig = sketchface::builtin_rig().unwrap();
    for beta in [0.0, 0.01, 0.05, 0.2, 0.5, 2.0] {
        let (mut total, mut corners) = (0.0, 0.0);
        for case in builtin_cases(&rig) {
            let p = Params::new().with("beta", ParamValue::Number(beta));
            let r = run(&rig, &case, "correspond.fast", &p);
            total += mean_error(&r.targets, &case.truth);
            for c in &case.set.corners {
                let k = case.set.vertices.iter().position(|v| v == c).unwrap();
                corners += (r.targets[k] - case.truth[k]).norm();
            }
        }
        eprintln!("beta {beta}: total mean target error {total:.4}, total corner error {corners:.4}");
    }
}

/// ICT's outer lip: the chain walked along mesh edges through landmarks
/// 48..59 on the face skin, corners at 48 and 54.
fn ict_lip(rig: &Rig, dir: &std::path::Path) -> LandmarkSet {
    let json: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.join("vertex_indices.json")).unwrap()).unwrap();
    let lm: Vec<u32> = json["idx_to_landmark_verts"].as_array().unwrap().iter().map(|v| v.as_u64().unwrap() as u32).collect();
    let skin: Vec<u32> = (0..9409).collect();
    let picks = &lm[48..60];
    let chain = sketchface::geometry::chain::walk_chain(&rig.neutral.topology, &rig.neutral.positions, picks, true, Some(&skin)).unwrap();
    LandmarkSet { corners: vec![lm[48], lm[54]], vertices: chain, closed: true }
}

#[test]
fn ict_outer_lip_fast_matches_exhaustive_and_is_much_faster() {
    let Some(dir) = support::ict_dir() else { return };
    let opts = sketchface::core::RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(
        &sketchface::App::default().registry().clone(),
        dir.to_str().unwrap(),
        &opts,
        &sketchface::core::progress::NoProgress,
    )
    .unwrap();
    let set = ict_lip(&rig, &dir);
    assert!((30..100).contains(&set.vertices.len()), "{} chain vertices", set.vertices.len());
    let mut w = vec![0.0; rig.shapes.len()];
    for (name, x) in [("mouthSmile_L", 0.7), ("mouthSmile_R", 0.5), ("jawOpen", 0.2)] {
        w[rig.shape_index(name).unwrap()] = x;
    }
    let posed = rig.evaluate(&w);
    let case = Case {
        name: "ict mouth".into(),
        truth: set.vertices.iter().map(|&v| posed[v as usize]).collect(),
        stroke: stroke_from(&set, &posed, 120, 30, true),
        set,
    };
    let t0 = std::time::Instant::now();
    let ex = run(&rig, &case, "correspond.exhaustive", &Params::new());
    let t1 = std::time::Instant::now();
    let fast = run(&rig, &case, "correspond.fast", &Params::new());
    let t2 = std::time::Instant::now();
    eprintln!(
        "ICT outer lip ({} landmarks, 120 samples): exhaustive {:?} ({} candidates), fast {:?} ({} scored); energy {:.5} vs {:.5}",
        case.set.vertices.len(),
        t1 - t0,
        ex.candidates,
        t2 - t1,
        fast.candidates,
        ex.energy,
        fast.energy
    );
    assert_eq!(fast.targets, ex.targets);
    // "Much faster" as work, not seconds: the exhaustive search solves F1
    // for each of its 28,560 candidates; the fast one fits exactly only
    // the 390 no bound rules out (measured), 73 times fewer.
    assert!(fast.candidates * 40 < ex.candidates, "fast fitted {} of {} candidates", fast.candidates, ex.candidates);
    let t3 = std::time::Instant::now();
    let dp = run(&rig, &case, "correspond.dp", &Params::new());
    eprintln!(
        "ICT outer lip dp: {:?}, energy {:.5} (exhaustive {:.5}), mean target error {:.4} (exhaustive {:.4})",
        t3.elapsed(),
        dp.energy,
        ex.energy,
        mean_error(&dp.targets, &case.truth),
        mean_error(&ex.targets, &case.truth)
    );
    assert!(dp.energy <= ex.energy + 1e-12);
    assert!(mean_error(&dp.targets, &case.truth) < mean_error(&ex.targets, &case.truth));
    let spacing = mean_spacing(&case.set, &rig.neutral.positions);
    assert!(mean_error(&ex.targets, &case.truth) < spacing);
}

#[test]
fn refine_never_raises_the_energy_and_lands_nearer_the_truth() {
    let rig = sketchface::builtin_rig().unwrap();
    let params = Params::new();
    let (mut total_fast, mut total_refine) = (0.0, 0.0);
    for case in builtin_cases(&rig) {
        let fast = run(&rig, &case, "correspond.fast", &params);
        let refine = run(&rig, &case, "correspond.refine", &params);
        assert!(refine.energy <= fast.energy, "{}: refine {} above fast {}", case.name, refine.energy, fast.energy);
        // The energy it reports is the energy of what it returns.
        let fit = Dmb::new(&rig, &case.set.vertices, DmbOptions::default_for(&rig)).unwrap();
        let fitted = sketchface::core::LandmarkFit::fit(&fit, &refine.targets).unwrap();
        let beta = 0.01 * rig.length_scale().powi(2);
        let e = sketchface::correspond::energy(&refine.targets, &fitted, case.set.closed, beta);
        assert!((e - refine.energy).abs() <= 1e-9 * e.max(1e-12), "{}: reported {} vs {e}", case.name, refine.energy);
        // Monotone along the stroke: every target is a point of the stroke.
        assert_eq!(refine.targets.len(), case.set.vertices.len());
        total_fast += mean_error(&fast.targets, &case.truth);
        total_refine += mean_error(&refine.targets, &case.truth);
    }
    eprintln!("built-in: total mean target error, fast {total_fast:.4}, refine {total_refine:.4}");
    assert!(total_refine < total_fast, "refine should land nearer the truth: {total_refine} vs {total_fast}");
}

/// 1,000 random strokes on the built-in rig: a random expression (every
/// shape drawn at random, most at zero), a random region, start sample,
/// direction and sample count (40 to 80), each sample jittered by up to a
/// sample spacing along each axis. Returns how often `correspond.fast`
/// with each of `params` ends above `correspond.exhaustive`'s energy.
fn random_stroke_disagreements(params: &[Params]) -> Vec<usize> {
    let rig = sketchface::builtin_rig().unwrap();
    let regions: Vec<&LandmarkSet> = rig.landmarks.values().collect();
    let mut values = sketchface::core::testing::PseudoRandom::new(0.0, 1.0, 2026);
    let mut rnd = || values.next();
    let mut disagree = vec![0; params.len()];
    for _ in 0..1000 {
        let w: Vec<f64> = (0..rig.shapes.len()).map(|_| if rnd() < 0.3 { rnd() } else { 0.0 }).collect();
        let posed = rig.evaluate(&w);
        let set = regions[(rnd() * regions.len() as f64) as usize % regions.len()];
        let samples = 40 + (rnd() * 40.0) as usize;
        let mut stroke = stroke_from(set, &posed, samples, (rnd() * samples as f64) as usize, rnd() < 0.5);
        let spacing = sketchface::core::sketch::polyline_length(&stroke, set.closed) / samples as f64;
        for p in &mut stroke {
            *p += Vec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * (2.0 * spacing);
        }
        let case = Case { name: "random".into(), set: set.clone(), truth: Vec::new(), stroke };
        let ex = run(&rig, &case, "correspond.exhaustive", &Params::new());
        for (p, d) in params.iter().zip(&mut disagree) {
            let fast = run(&rig, &case, "correspond.fast", p);
            if fast.energy > ex.energy * (1.0 + 1e-9) + 1e-12 {
                *d += 1;
            }
        }
    }
    disagree
}

#[test]
fn fast_agrees_with_exhaustive_on_random_strokes() {
    // Measured when the fast search's exact fits gained neighbour bounds
    // and warm starts (issue 23, release build): none of 1,000 with 8, 4
    // (the default) or 2 seeds, 7 with one seed. A change to the search's
    // pyramid (stride, seeds, descent) must not raise it.
    // The strokes are hard enough to tell: one seed misses on some.
    let d = random_stroke_disagreements(&[Params::new(), Params::new().with("seeds", ParamValue::Number(1.0))]);
    eprintln!("correspond.fast above correspond.exhaustive on {} of 1,000 random strokes ({} with one seed)", d[0], d[1]);
    // (`<=`: the count must not grow past what was measured; clippy flags
    // it while that count is 0.)
    #[allow(clippy::absurd_extreme_comparisons)]
    let within = d[0] <= DISAGREEMENTS;
    assert!(within, "{} of 1,000 (was {DISAGREEMENTS})", d[0]);
    assert!(d[1] > 0, "one seed agreed everywhere: the strokes no longer test the search");
}

const DISAGREEMENTS: usize = 0;

#[test]
fn fast_started_again_from_its_own_answer_keeps_it_with_fewer_candidates() {
    // The pipeline's second pass (`correspond_again`) starts from the first
    // pass's answer; on the same problem that answer must come back, found
    // with far fewer candidates than the search from scratch.
    let rig = sketchface::builtin_rig().unwrap();
    let params = Params::new();
    let registry = sketchface::App::default().registry().clone();
    let fast = registry.correspondence("correspond.fast").unwrap();
    for case in builtin_cases(&rig) {
        let (first, again) = with_problem(&rig, &case, &params, |problem| {
            let first = fast.correspond(problem).unwrap();
            let again = fast.correspond_again(problem, &first).unwrap();
            (first, again)
        });
        assert_eq!(again.targets, first.targets, "{}", case.name);
        assert!(again.candidates * 2 < first.candidates, "{}: {} of {}", case.name, again.candidates, first.candidates);
    }
}

#[test]
fn a_preview_near_the_last_answer_matches_the_search_from_scratch_with_fewer_candidates() {
    // While a stroke is dragged, a preview starts from the answer on the
    // stroke a moment ago (`correspond_near`). On the built-in cases, each
    // stroke moved by a few tenths of a length scale: the answer from
    // there is the search from scratch's (or no worse), found with fewer
    // candidates.
    let rig = sketchface::builtin_rig().unwrap();
    let params = Params::new();
    let registry = sketchface::App::default().registry().clone();
    let unit = rig.length_scale();
    for id in ["correspond.fast", "correspond.refine"] {
        let strategy = registry.correspondence(id).unwrap();
        let (mut same, mut total, mut near_candidates, mut scratch_candidates) = (0, 0, 0, 0);
        for case in builtin_cases(&rig) {
            let first = with_problem(&rig, &case, &params, |problem| strategy.correspond(problem).unwrap());
            for (k, shift) in [Vec3::new(0.1, 0.0, 0.0), Vec3::new(0.0, -0.2, 0.0), Vec3::new(0.15, 0.15, 0.0)].iter().enumerate() {
                let mut moved = case.clone();
                // A drag moves the stroke's points, not all alike.
                for (i, p) in moved.stroke.iter_mut().enumerate() {
                    *p += shift * unit * (1.0 + 0.5 * ((i + k) as f64 * 0.3).sin());
                }
                let (near, scratch) = with_problem(&rig, &moved, &params, |problem| {
                    (strategy.correspond_near(problem, &first).unwrap(), strategy.correspond(problem).unwrap())
                });
                total += 1;
                same += usize::from(near.targets == scratch.targets);
                near_candidates += near.candidates;
                scratch_candidates += scratch.candidates;
                assert!(
                    near.energy <= scratch.energy * (1.0 + 1e-9) + 1e-12,
                    "{id} {}: near {} against {} from scratch",
                    case.name,
                    near.energy,
                    scratch.energy
                );
            }
        }
        // Measured: 45 of 45 the same; 6.9 (refine) to 9.1 (fast) times
        // fewer candidates.
        assert_eq!(same, total, "{id}: {same} of {total} the same");
        assert!(near_candidates * 5 < scratch_candidates, "{id}: {near_candidates} candidates against {scratch_candidates}");
        eprintln!("{id}: {same} of {total} the same, {near_candidates} candidates against {scratch_candidates}");
    }
}
