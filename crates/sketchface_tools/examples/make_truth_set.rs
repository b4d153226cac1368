//! Writes the truth examples of `examples/truth-*`: ICT-FaceKit jobs whose
//! strokes were drawn from known random expressions, as an artist would
//! draw them: each stroke from a random start point, in a random
//! direction, with 0.5 px of jitter. Six mouth-only jobs (2-4 mouth shapes),
//! six five-region jobs, and four exaggerated ones (weights 1.3-1.8, beyond
//! what the shapes span). Weights 0.3-1. Then seven past the rig's reach one
//! way each ([`BEYOND`]: brows 1.5x and 2x, a jaw beyond jawOpen, a mouth
//! wider than the smile, eyes wider than eyeWide, every stroke of a
//! five-region job scaled 1.3x and 0.7x about its centre; `stroke_scale` in
//! their truth.json). Deterministic (fixed seeds).
//! `cargo run --release -p sketchface_tools --example make_truth_set`
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sketchface_core::testing::pseudo_random;
use sketchface_core::{RigReadOptions, Stroke, Vec2};

const MOUTH: [&str; 14] = [
    "jawOpen",
    "mouthSmile_L",
    "mouthSmile_R",
    "mouthFrown_L",
    "mouthFrown_R",
    "mouthPucker",
    "mouthFunnel",
    "mouthStretch_L",
    "mouthStretch_R",
    "mouthLowerDown_L",
    "mouthLowerDown_R",
    "mouthUpperUp_L",
    "mouthUpperUp_R",
    "mouthDimple_L",
];
const EYES: [&str; 6] = ["eyeBlink_L", "eyeBlink_R", "eyeWide_L", "eyeWide_R", "eyeSquint_L", "eyeSquint_R"];
const BROWS: [&str; 6] = ["browInnerUp_L", "browInnerUp_R", "browOuterUp_L", "browOuterUp_R", "browDown_L", "browDown_R"];

fn pick<'a>(from: &[&'a str], n: usize, r: &mut impl FnMut() -> f64) -> Vec<&'a str> {
    let mut pool: Vec<&str> = from.to_vec();
    let mut out = Vec::new();
    while out.len() < n && !pool.is_empty() {
        let k = ((r() * pool.len() as f64) as usize).min(pool.len() - 1);
        out.push(pool.remove(k));
    }
    out
}

/// How an example beyond the rig's reach is made: explicit weights, or a
/// random in-span expression whose strokes are scaled about their centres.
struct Beyond {
    what: &'static str,
    five: bool,
    weights: &'static [(&'static str, f64)],
    stroke_scale: f64,
}

/// Examples 16-22: past what the shapes reach, one way each (issue 19).
const BEYOND: [Beyond; 7] = [
    Beyond {
        what: "brows raised 1.5x beyond their shapes",
        five: true,
        weights: &[("browInnerUp_L", 1.5), ("browInnerUp_R", 1.5), ("browOuterUp_L", 1.5), ("browOuterUp_R", 1.5)],
        stroke_scale: 1.0,
    },
    Beyond {
        what: "brows raised 2x beyond their shapes",
        five: true,
        weights: &[("browInnerUp_L", 2.0), ("browInnerUp_R", 2.0), ("browOuterUp_L", 2.0), ("browOuterUp_R", 2.0)],
        stroke_scale: 1.0,
    },
    Beyond { what: "a jaw dropped beyond jawOpen", five: false, weights: &[("jawOpen", 1.6)], stroke_scale: 1.0 },
    Beyond {
        what: "a mouth wider than the smile",
        five: false,
        weights: &[("mouthSmile_L", 1.7), ("mouthSmile_R", 1.7), ("mouthStretch_L", 1.3), ("mouthStretch_R", 1.3)],
        stroke_scale: 1.0,
    },
    Beyond { what: "eyes wider than eyeWide", five: true, weights: &[("eyeWide_L", 1.9), ("eyeWide_R", 1.9)], stroke_scale: 1.0 },
    Beyond { what: "a five-region expression with every stroke scaled 1.3x", five: true, weights: &[], stroke_scale: 1.3 },
    Beyond { what: "a five-region expression with every stroke scaled 0.7x", five: true, weights: &[], stroke_scale: 0.7 },
];

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    for k in 0..16 + BEYOND.len() {
        let name = format!("truth-{k:02}");
        let beyond = k.checked_sub(16).map(|b| &BEYOND[b]);
        let five = beyond.map_or(k >= 6, |b| b.five);
        let exaggerated = (12..16).contains(&k);
        let seq = pseudo_random(64, 0.0, 1.0, 1000 + k as u64);
        let mut i = 0;
        let mut r = move || {
            i += 1;
            seq[i % seq.len()]
        };
        let weights: std::collections::BTreeMap<String, f64> = match beyond {
            Some(b) if !b.weights.is_empty() => b.weights.iter().map(|(s, w)| ((*s).to_owned(), *w)).collect(),
            _ => {
                let mut shapes = pick(&MOUTH, 2 + (r() * 3.0) as usize, &mut r);
                if five {
                    shapes.extend(pick(&EYES, 1 + (r() * 2.0) as usize, &mut r));
                    shapes.extend(pick(&BROWS, 1 + (r() * 2.0) as usize, &mut r));
                }
                let (lo, hi) = if exaggerated { (1.3, 1.8) } else { (0.3, 1.0) };
                shapes.iter().map(|s| ((*s).to_owned(), ((lo + (hi - lo) * r()) * 100.0).round() / 100.0)).collect()
            }
        };
        let stroke_scale = beyond.map_or(1.0, |b| b.stroke_scale);
        let dir = root.join(&name);
        std::fs::create_dir_all(&dir)?;
        let regions: Vec<&str> = if five { vec!["mouth", "eye_l", "eye_r", "brow_l", "brow_r"] } else { vec!["mouth"] };
        let list: Vec<String> = regions.iter().map(|r| format!("        #{{ name: \"{r}\", landmarks: rig::{r}() }},")).collect();
        let what = match beyond {
            Some(b) => format!("{} (past the rig's reach)", b.what),
            None if exaggerated => "an exaggerated expression (weights beyond 1)".to_owned(),
            None => "a known expression".to_owned(),
        };
        let what = if stroke_scale != 1.0 { format!("{what}; truth.json holds the expression before scaling") } else { what };
        let job = format!(
            "// Truth example {k}: strokes drawn from {what} in truth.json, from a random\n// start, in a random direction, with 0.5 px jitter\n// (crates/sketchface_tools/examples/make_truth_set.rs).\nimport \"rigs/ict\" as rig;\n#{{\n    rig: rig::rig(), camera: rig::camera(),\n    lifting_surface: rig::skin(), roi: rig::roi(),\n    strokes: \"strokes.svg\",\n    regions: [\n{}\n    ],\n}}\n",
            list.join("\n")
        );
        let script = dir.join("job.rhai");
        std::fs::write(&script, job)?;
        let loaded = sketchface_script::load_job(&script, Arc::new(AtomicBool::new(false)))?;
        let opts = RigReadOptions { neutral: loaded.spec.rig.neutral.clone(), ..Default::default() };
        let rig = sketchface::load_rig(
            &sketchface::App::default().registry().clone(),
            &loaded.spec.rig.path,
            &opts,
            &sketchface_core::progress::NoProgress,
        )?;
        let posed = rig.evaluate(&rig.weights_from_map(&weights)?);
        let camera = sketchface_script::job_camera(&loaded, &rig)?;
        let strokes: Vec<Stroke> = sketchface_script::region_chains(&loaded, &rig)?
            .into_iter()
            .map(|(region, set)| {
                let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
                let mut pts = sketchface_core::sketch::resample(&px, set.closed, 64);
                if stroke_scale != 1.0 {
                    let centre = pts.iter().sum::<Vec2>() / pts.len() as f64;
                    for p in &mut pts {
                        *p = centre + (*p - centre) * stroke_scale;
                    }
                }
                if set.closed {
                    let start = (r() * pts.len() as f64) as usize % pts.len();
                    pts.rotate_left(start);
                }
                if r() < 0.5 {
                    pts.reverse();
                }
                for p in &mut pts {
                    *p += Vec2::new(r() - 0.5, r() - 0.5);
                }
                Stroke { region, points: pts, closed: set.closed }
            })
            .collect();
        std::fs::write(dir.join("strokes.svg"), sketchface_pipeline::demo::strokes_svg(&camera, &strokes))?;
        let truth = if stroke_scale != 1.0 {
            serde_json::json!({ "weights": weights, "stroke_scale": stroke_scale })
        } else {
            serde_json::json!({ "weights": weights })
        };
        std::fs::write(dir.join("truth.json"), serde_json::to_string_pretty(&truth)?)?;
        println!("{name}: {weights:?}");
    }
    Ok(())
}
