//! Writes the truth examples of `examples/truth-*`: ICT-FaceKit jobs whose
//! strokes were drawn from known random expressions, as an artist would
//! draw them: each stroke from a random start point, in a random
//! direction, with 0.5 px of jitter. Six mouth-only jobs (2-4 mouth shapes),
//! six five-region jobs, and four exaggerated ones (weights 1.3-1.8, beyond
//! what the shapes span). Weights 0.3-1. Deterministic (fixed seeds).
//! `cargo run --release -p sketchface_script --example make_truth_set`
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

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples");
    for k in 0..16 {
        let name = format!("truth-{k:02}");
        let five = k >= 6;
        let exaggerated = k >= 12;
        let seq = pseudo_random(64, 0.0, 1.0, 1000 + k as u64);
        let mut i = 0;
        let mut r = move || {
            i += 1;
            seq[i % seq.len()]
        };
        let mut shapes = pick(&MOUTH, 2 + (r() * 3.0) as usize, &mut r);
        if five {
            shapes.extend(pick(&EYES, 1 + (r() * 2.0) as usize, &mut r));
            shapes.extend(pick(&BROWS, 1 + (r() * 2.0) as usize, &mut r));
        }
        let (lo, hi) = if exaggerated { (1.3, 1.8) } else { (0.3, 1.0) };
        let weights: std::collections::BTreeMap<String, f64> =
            shapes.iter().map(|s| ((*s).to_owned(), ((lo + (hi - lo) * r()) * 100.0).round() / 100.0)).collect();
        let dir = root.join(&name);
        std::fs::create_dir_all(&dir)?;
        let regions: Vec<&str> = if five { vec!["mouth", "eye_l", "eye_r", "brow_l", "brow_r"] } else { vec!["mouth"] };
        let list: Vec<String> = regions.iter().map(|r| format!("        #{{ name: \"{r}\", landmarks: rig::{r}() }},")).collect();
        let what = if exaggerated { "an exaggerated expression (weights beyond 1)" } else { "a known expression" };
        let job = format!(
            "// Truth example {k}: strokes drawn from {what} in truth.json, from a random\n// start, in a random direction, with 0.5 px jitter\n// (crates/sketchface_script/examples/make_truth_set.rs).\nimport \"rigs/ict\" as rig;\n#{{\n    rig: rig::rig(), camera: rig::camera(),\n    lifting_surface: rig::skin(), roi: rig::roi(),\n    strokes: \"strokes.svg\",\n    regions: [\n{}\n    ],\n}}\n",
            list.join("\n")
        );
        let script = dir.join("job.rhai");
        std::fs::write(&script, job)?;
        let loaded = sketchface_script::load_job(&script, Arc::new(AtomicBool::new(false)))?;
        let opts = RigReadOptions { neutral: loaded.spec.rig.neutral.clone(), ..Default::default() };
        let rig =
            sketchface::load_rig(&sketchface::default_registry(), &loaded.spec.rig.path, &opts, &sketchface_core::progress::NoProgress)?;
        let posed = rig.evaluate(&rig.weights_from_map(&weights)?);
        let camera = sketchface_script::job_camera(&loaded, &rig)?;
        let strokes: Vec<Stroke> = sketchface_script::region_chains(&loaded, &rig)?
            .into_iter()
            .map(|(region, set)| {
                let px: Vec<Vec2> = set.vertices.iter().map(|&v| camera.project(&posed[v as usize]).0).collect();
                let mut pts = sketchface_core::sketch::resample(&px, set.closed, 64);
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
        std::fs::write(dir.join("truth.json"), serde_json::to_string_pretty(&serde_json::json!({ "weights": weights }))?)?;
        println!("{name}: {weights:?}");
    }
    Ok(())
}
