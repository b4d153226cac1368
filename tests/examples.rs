//! Every example job in examples/ runs, its landmarks land on its strokes,
//! and where the strokes were drawn from a known expression (truth.json) the
//! result reproduces it in 3D.

mod support;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

/// Per truth example: the face error (cm, mean over the ROI against the
/// expression the strokes were drawn from) and the triangles F2 folds
/// against F1, as measured (BENCHMARKS.md, "Beyond the blendshapes"). A
/// run may come within 1.3x of the error and at most the folds.
const MEASURED: [(&str, f64, usize); 27] = [
    ("ict-open-mouth", 0.0402, 0),
    ("toon-wink", 0.0068, 0),
    ("ict-smile", 0.0379, 1),
    ("ict-surprised", 0.0283, 0),
    ("truth-00", 0.0136, 0),
    ("truth-01", 0.0055, 0),
    ("truth-02", 0.0204, 0),
    ("truth-03", 0.0169, 0),
    ("truth-04", 0.0515, 2),
    ("truth-05", 0.0307, 3),
    ("truth-06", 0.0572, 1),
    ("truth-07", 0.0340, 0),
    ("truth-08", 0.0315, 0),
    ("truth-09", 0.0962, 0),
    ("truth-10", 0.0340, 0),
    ("truth-11", 0.0170, 0),
    ("truth-12", 0.2270, 4),
    ("truth-13", 0.0839, 1),
    ("truth-14", 0.1164, 1),
    ("truth-15", 0.1832, 1),
    ("truth-16", 0.0522, 0),
    ("truth-17", 0.0833, 0),
    ("truth-18", 0.4392, 2),
    ("truth-19", 0.2342, 0),
    ("truth-20", 0.0055, 0),
    ("truth-21", 0.2590, 4),
    ("truth-22", 0.2121, 4),
];

#[test]
fn every_example_runs_and_meets_its_strokes() {
    let root = support::root().join("examples");
    let mut jobs: Vec<PathBuf> =
        std::fs::read_dir(&root).unwrap().filter_map(|e| e.ok()).map(|e| e.path().join("job.rhai")).filter(|p| p.is_file()).collect();
    jobs.sort();
    assert!(jobs.len() >= 4, "{jobs:?}");
    let mut in_span = Vec::new();
    let ict_present = support::ict_dir().is_some();
    let registry = sketchface::App::default().registry().clone();
    let mut session = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone());
    for path in jobs {
        if path.parent().is_some_and(|d| d.ends_with("own-rig")) {
            // Its rig is made by the commands in its README: tests/rig_init.rs runs them.
            continue;
        }
        let mut loaded = sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))).unwrap();
        if loaded.spec.rig.data && !ict_present {
            continue;
        }
        let mut rigs = |p: &str, n: Option<&str>| {
            let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
            sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
        };
        let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap();
        let r = session.run(&job, &NoProgress).unwrap();
        for (g, reg) in r.regions.iter().zip(&job.regions) {
            let n = reg.chain.vertices.len() as f64;
            assert!(g.result.landmark_sq_px / n < 0.25, "{}: {} {:?}", path.display(), g.name, g.result);
            assert!(
                g.result.landmark_sq_px * 50.0 < g.f1.landmark_sq_px.max(1e-9),
                "{}: {} F1+F2 far below F1 alone",
                path.display(),
                g.name
            );
        }
        let tmp = tempfile::tempdir().unwrap();
        sketchface_outputs::write_outputs(&sketchface::App::default().registry().clone(), &job, &r, tmp.path()).unwrap();
        let truth = path.parent().unwrap().join("truth.json");
        if truth.is_file() {
            let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&truth).unwrap()).unwrap();
            let map: std::collections::BTreeMap<String, f64> = serde_json::from_value(v["weights"].clone()).unwrap();
            // Strokes scaled about their centres: past the rig's reach, the
            // expression before scaling only a reference.
            let scaled = v["stroke_scale"].as_f64().is_some_and(|s| s != 1.0);
            let expected = job.rig.evaluate(&job.rig.weights_from_map(&map).unwrap());
            let roi = job.roi.clone().unwrap();
            let (mean, max) = sketchface::eval::error_3d(&r.positions, &expected, Some(&roi));
            let (f1_mean, _) = sketchface::eval::error_3d(&r.f1_positions, &expected, Some(&roi));
            let (neutral_mean, _) = sketchface::eval::error_3d(&job.rig.neutral.positions, &expected, Some(&roi));
            eprintln!(
                "{}: mean 3D error over the ROI {mean:.4} cm (max {max:.3}); F1 alone {f1_mean:.4} cm; neutral {neutral_mean:.4} cm",
                path.display()
            );
            let name = path.parent().and_then(|d| d.file_name()).unwrap().to_string_lossy().into_owned();
            let (_, error, folds) = MEASURED.iter().find(|m| m.0 == name).unwrap_or_else(|| panic!("{name}: no measured bound"));
            assert!(mean <= 1.3 * error, "{name}: face error {mean} cm against {error} measured");
            assert!(
                r.distortion.flipped_triangles <= *folds,
                "{name}: F2 folded {} triangles, {folds} measured",
                r.distortion.flipped_triangles
            );
            if scaled {
                // Nothing to come near in 3D: the bounds above hold it.
            } else if map.values().any(|&w| w > 1.0) {
                // Drawn beyond what the shapes span (weights 1.3-2): the
                // face cannot follow in 3D. It must come nearer than the
                // neutral.
                assert!(mean < 0.75 * neutral_mean, "{}: {mean} against the neutral's {neutral_mean}", path.display());
            } else {
                // Measured 0.006-0.096 cm, mean 0.034 (BENCHMARKS.md); F2
                // adds at most 8 % to F1's error. Bounds with room for
                // floating-point differences between machines.
                assert!(mean < 0.10, "{}: mean 3D error {mean} (F1 alone {f1_mean})", path.display());
                assert!(mean <= 1.1 * f1_mean + 0.0005, "{}: F2 raised the error to {mean} from F1's {f1_mean}", path.display());
                in_span.push(mean);
            }
        }
    }
    if !in_span.is_empty() {
        let mean = in_span.iter().sum::<f64>() / in_span.len() as f64;
        eprintln!("in-span truth examples: mean face error {mean:.4} cm over {}", in_span.len());
        assert!(mean <= 0.05, "mean face error over the in-span truth examples {mean} > 0.05 cm");
    }
}

/// Runs `job` (a copy of an example with its strokes replaced by `strokes`,
/// as stroke JSON) and returns the final chains in pixels, and the notes.
fn run_with_strokes(
    example: &str,
    strokes: &[(&str, Vec<sketchface::core::Vec2>, bool)],
) -> (Vec<Vec<sketchface::core::Vec2>>, Vec<Vec<String>>) {
    let (job, r) = run_edited(example, strokes, &[]);
    let px =
        job.regions.iter().map(|g| g.chain.vertices.iter().map(|&v| job.camera.project(&r.positions[v as usize]).0).collect()).collect();
    (px, r.regions.iter().map(|g| g.stroke_notes.clone()).collect())
}

/// As [`run_with_strokes`], with the job script's text edited (`(from, to)`
/// replacements), returning the job and its result.
fn run_edited(
    example: &str,
    strokes: &[(&str, Vec<sketchface::core::Vec2>, bool)],
    edits: &[(&str, &str)],
) -> (sketchface_pipeline::Job, sketchface_pipeline::JobResult) {
    let src = support::root().join("examples").join(example);
    let dir = tempfile::tempdir().unwrap();
    let mut text = std::fs::read_to_string(src.join("job.rhai")).unwrap().replace("strokes: \"strokes.svg\"", "strokes: \"s.json\"");
    for (from, to) in edits {
        assert!(text.contains(from), "{from} is not in the job");
        text = text.replace(from, to);
    }
    std::fs::write(dir.path().join("job.rhai"), text).unwrap();
    let list: Vec<serde_json::Value> = strokes
        .iter()
        .map(|(r, p, c)| serde_json::json!({ "region": r, "closed": c, "points": p.iter().map(|q| [q.x, q.y]).collect::<Vec<_>>() }))
        .collect();
    std::fs::write(dir.path().join("s.json"), serde_json::to_vec(&serde_json::json!({ "strokes": list })).unwrap()).unwrap();
    let mut loaded = sketchface_script::load_job(&dir.path().join("job.rhai"), Arc::new(AtomicBool::new(false))).unwrap();
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |p: &str, n: Option<&str>| {
        let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
        sketchface::load_rig(&registry, p, &opts, &NoProgress).map(Arc::new)
    };
    let job = sketchface_script::build_job(&mut loaded, &registry, &mut rigs).unwrap();
    let r = sketchface_pipeline::Session::new(sketchface::App::default().registry().clone()).run(&job, &NoProgress).unwrap();
    (job, r)
}

/// The clean strokes of the ICT surprised job (all five regions), as
/// (region, points, closed).
fn surprised_strokes() -> Vec<(&'static str, Vec<sketchface::core::Vec2>, bool)> {
    let src = support::root().join("examples/ict-surprised");
    let mut loaded = sketchface_script::load_job(&src.join("job.rhai"), Arc::new(AtomicBool::new(false))).unwrap();
    let strokes = sketchface_script::read_region_strokes(&mut loaded, &sketchface::App::default().registry().clone()).unwrap();
    strokes
        .iter()
        .map(|(s, _)| {
            (["mouth", "eye_l", "eye_r", "brow_l", "brow_r"].into_iter().find(|r| *r == s.region).unwrap(), s.points.clone(), s.closed)
        })
        .collect()
}

/// A stroke over part of a feature constrains that part: on ICT's surprised
/// job, the upper lip alone and the outer half of a brow each land their
/// landmarks within 1 px of where the whole strokes put them, the rest
/// follows F1 (or stays where it was, by `rest: "stay"`).
#[test]
fn partial_strokes_constrain_the_part_they_cover() {
    use sketchface::core::Vec2;
    if support::ict_dir().is_none() {
        return;
    }
    let clean = surprised_strokes();
    // Today's default strategy (the example names correspond.fast).
    let default = ("strategy: \"correspond.fast\",", "");
    let (base_job, base) = run_edited("ict-surprised", &clean, &[default]);
    let seen = |job: &sketchface_pipeline::Job, r: &sketchface_pipeline::JobResult, v: u32| job.camera.project(&r.positions[v as usize]).0;
    // The part drawn runs along the whole stroke between two of the whole
    // strokes' landmarks (their final pixels lie on it), cut there exactly.
    let cut = |k: usize, from: u32, to: u32| -> Vec<Vec2> {
        let line = &clean[k].1;
        let (p, q) = (seen(&base_job, &base, from), seen(&base_job, &base, to));
        let near = |x: &Vec2| (0..line.len()).min_by(|&i, &j| (line[i] - x).norm().total_cmp(&(line[j] - x).norm())).unwrap();
        let (i, j) = (near(&p), near(&q));
        let (lo, hi, flip) = if i < j { (i, j, false) } else { (j, i, true) };
        let mut part: Vec<Vec2> = line[lo + 1..hi].to_vec();
        let (first, last) = if flip { (q, p) } else { (p, q) };
        part.insert(0, first);
        part.push(last);
        part
    };
    let mouth_chain = &base_job.regions[0].chain;
    let (c0, c1) = (mouth_chain.corners[0], mouth_chain.corners[1]);
    let brow_chain = &base_job.regions[3].chain.vertices;
    let (brow_mid, brow_end) = (brow_chain[brow_chain.len() / 2], brow_chain[brow_chain.len() - 1]);
    let cases: Vec<(&str, usize, Vec<Vec2>, &str, &str)> = vec![
        ("one lip only", 0, cut(0, c0, c1), "#{ name: \"mouth\", landmarks: rig::mouth() }", ""),
        ("half a brow", 3, cut(3, brow_mid, brow_end), "#{ name: \"brow_l\", landmarks: rig::brow_l() }", ""),
        ("one lip, the rest stays", 0, cut(0, c0, c1), "#{ name: \"mouth\", landmarks: rig::mouth() }", "rest: \"stay\","),
    ];
    for (what, k, part, region_text, rest) in cases {
        let mut strokes = clean.clone();
        strokes[k].1 = part;
        strokes[k].2 = false;
        let marked = region_text.replace(" }", ", partial: true }");
        let (job, r) = run_edited("ict-surprised", &strokes, &[(region_text, &marked), (default.0, rest)]);
        let (cover, left, note) =
            sketchface_pipeline::partial::covered(&mut Default::default(), &job, &sketchface_deform_dmb::DmbFit, &job.regions[k]).unwrap();
        eprintln!(
            "{what}: {note}; corners {:?} of {}",
            job.regions[k].chain.corners.iter().map(|c| job.regions[k].chain.vertices.iter().position(|x| x == c)).collect::<Vec<_>>(),
            job.regions[k].chain.vertices.len()
        );
        assert!(cover.vertices.len() >= 4 && !left.is_empty(), "{what}: covers {} and leaves {}", cover.vertices.len(), left.len());
        assert!(r.regions[k].stroke_notes.iter().any(|t| t.contains("partial stroke")), "{what}: {:?}", r.regions[k].stroke_notes);
        // The part drawn, exactly on its stroke; as a curve within 1 px of
        // the whole strokes' result (each landmark's distance to that
        // result's chain), and, where the rest follows F1, landmark by
        // landmark within 2 px (with half the feature F1 weighs the shapes
        // differently, and the landmarks slide along the stroke by up to
        // 1.6 px on the brow; BENCHMARKS.md). Where the rest stays, the
        // other lip is held shut, so the face is not the whole strokes' one.
        let full: Vec<Vec2> = job.regions[k].chain.vertices.iter().map(|&v| seen(&base_job, &base, v)).collect();
        let closed = job.regions[k].chain.closed;
        let curve = cover.vertices.iter().map(|&v| sketchface::eval::point_polyline(&seen(&job, &r, v), &full, closed)).sum::<f64>()
            / cover.vertices.len() as f64;
        let gap = cover.vertices.iter().map(|&v| (seen(&job, &r, v) - seen(&base_job, &base, v)).norm()).sum::<f64>()
            / cover.vertices.len() as f64;
        eprintln!(
            "{what}: the {} landmarks drawn lie {curve:.3} px from the whole strokes' chain, {gap:.3} px from their own places in it",
            cover.vertices.len()
        );
        assert!(curve < 1.0, "{what}: {curve} px from the whole strokes' chain");
        if rest.is_empty() {
            assert!(gap < 2.0, "{what}: {gap} px from their places");
        }
        assert!(r.regions[k].result.landmark_sq_px < 1e-6, "{what}: {}", r.regions[k].result.landmark_sq_px);
        // The rest: following F1 it moves with the face; staying, it is
        // where the neutral face has it.
        let moved =
            left.iter().map(|&v| (seen(&job, &r, v) - job.camera.project(&job.rig.neutral.positions[v as usize]).0).norm()).sum::<f64>()
                / left.len() as f64;
        eprintln!("{what}: the {} landmarks left moved {moved:.3} px on screen", left.len());
        if rest.is_empty() {
            assert!(moved > 1.0, "{what}: the rest did not follow F1 ({moved} px)");
        } else {
            assert!(moved < 1e-6, "{what}: the rest moved {moved} px");
        }
    }
}

#[test]
fn strokes_as_hands_draw_them_give_the_clean_result() {
    use sketchface::core::Vec2;
    if support::ict_dir().is_none() {
        return;
    }
    // The clean strokes of the ICT surprised job (all five regions).
    let clean = surprised_strokes();
    let (base, _) = run_with_strokes("ict-surprised", &clean);
    let mean_gap = |a: &[Vec2], b: &[Vec2]| a.iter().zip(b).map(|(p, q)| (p - q).norm()).sum::<f64>() / a.len() as f64;
    let mouth = clean[0].1.clone();
    let n = mouth.len();
    let with_mouth = |pieces: Vec<(Vec<Vec2>, bool)>| -> Vec<(&str, Vec<Vec2>, bool)> {
        let mut v: Vec<(&str, Vec<Vec2>, bool)> = pieces.into_iter().map(|(p, c)| ("mouth", p, c)).collect();
        v.extend(clean[1..].iter().cloned());
        v
    };
    // The mouth as two strokes: the upper lip, then the lower lip drawn
    // from the other corner.
    let mut lower: Vec<Vec2> = mouth[n / 2..].to_vec();
    lower.push(mouth[0]);
    lower.reverse();
    let two = with_mouth(vec![(mouth[..=n / 2].to_vec(), false), (lower, false)]);
    // 15 % past its start, open.
    let mut over = mouth.clone();
    over.extend_from_slice(&mouth[..(n * 15) / 100]);
    // The last 10 % missing, open.
    let short = mouth[..n - n / 10].to_vec();
    // A brow with a hook where the pen lifted.
    let mut hooked = clean.clone();
    let b = &mut hooked[3].1;
    let (end, dir) = (b[b.len() - 1], (b[b.len() - 1] - b[b.len() - 4]).normalize());
    for k in 1..=4 {
        b.push(end - dir * (3.0 * k as f64) + Vec2::new(0.0, 2.0 * k as f64));
    }
    type Strokes<'a> = Vec<(&'a str, Vec<Vec2>, bool)>;
    let cases: Vec<(&str, Strokes, &str, usize)> = vec![
        ("two strokes", two, "joined 2 strokes", 0),
        ("overshoot", with_mouth(vec![(over, false)]), "trimmed an overshoot", 0),
        ("last 10 % missing", with_mouth(vec![(short, false)]), "closed a gap", 0),
        ("hooked brow", hooked, "ignored a hook", 3),
    ];
    for (what, strokes, note, region) in cases {
        let (px, notes) = run_with_strokes("ict-surprised", &strokes);
        assert!(notes[region].iter().any(|n| n.contains(note)), "{what}: notes {:?}", notes[region]);
        for (k, (a, b)) in base.iter().zip(&px).enumerate() {
            // On the parts drawn: a missing stretch is closed by a chord.
            let gap = mean_gap(a, b);
            let limit = if what == "last 10 % missing" && k == 0 { 2.5 } else { 1.0 };
            eprintln!("{what}: region {k} within {gap:.3} px of the clean result");
            assert!(gap < limit, "{what}: region {k} is {gap} px from the clean result");
        }
    }
}
