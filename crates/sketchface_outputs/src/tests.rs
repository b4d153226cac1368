use std::sync::Arc;

use sketchface_core::progress::NoProgress;
use sketchface_pipeline::{Session, demo};

use super::*;

fn registry() -> Registry {
    sketchface::App::default().registry().clone()
}

#[test]
fn the_outputs_are_written_whole_and_read_back() {
    let rig = Arc::new(sketchface::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
    let r = Session::new(registry()).run(&job, &NoProgress).unwrap();
    let registry = registry();
    let dir = tempfile::tempdir().unwrap();
    write_outputs(&registry, &job, &r, dir.path()).unwrap();
    if let Some(keep) = std::env::var_os("SKETCHFACE_KEEP_DEMO") {
        write_outputs(&registry, &job, &r, std::path::Path::new(&keep)).unwrap();
    }
    for f in ["result.obj", "result.glb", "weights.json", "report.json", "report.png"] {
        assert!(dir.path().join(f).is_file(), "{f}");
    }
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("report.json")).unwrap()).unwrap();
    assert_eq!(report["regions"].as_array().unwrap().len(), 5);
    assert!(report.get("face_error").is_none(), "no truth, no face error");
    let mut known = job.clone();
    known.truth = Some(r.weights.clone());
    write_outputs(&registry, &known, &r, dir.path()).unwrap();
    let report: serde_json::Value = serde_json::from_slice(&std::fs::read(dir.path().join("report.json")).unwrap()).unwrap();
    // The truth is F1's own weights: F1's face error is nil, and the
    // neutral's and the result's are the mean distances to the rig posed
    // with them, worked out here rather than by the report's code.
    let expected = rig.evaluate(&r.weights);
    let roi = job.roi.clone().unwrap();
    let mean =
        |p: &[sketchface_core::Vec3]| roi.iter().map(|&v| (p[v as usize] - expected[v as usize]).norm()).sum::<f64>() / roi.len() as f64;
    assert!(report["face_error"]["f1"].as_f64().unwrap() < 1e-9, "{}", report["face_error"]);
    assert!((report["face_error"]["neutral"].as_f64().unwrap() - mean(&rig.neutral.positions)).abs() < 1e-9);
    assert!((report["face_error"]["result"].as_f64().unwrap() - mean(&r.positions)).abs() < 1e-9);
    assert_eq!(report["face_error"]["unit"], "cm");
    let obj = sketchface_io_obj::read_obj(&dir.path().join("result.obj")).unwrap().mesh;
    assert_eq!(obj.vertex_count(), rig.vertex_count());
    assert!(obj.positions.iter().zip(&r.positions).all(|(a, b)| (a - b).norm() < 1e-5));
    // Without the glTF writer the outputs are an error, not a partial set.
    let mut bare = Registry::new();
    bare.add_plugin(|r: &mut Registry| {
        let _ = r;
    });
    let other = tempfile::tempdir().unwrap();
    let e = write_outputs(&bare, &job, &r, other.path()).unwrap_err().to_string();
    assert!(e.contains("io.obj") || e.contains("io.gltf"), "{e}");
    assert!(!other.path().join("weights.json").exists());
}

#[test]
fn a_run_writes_its_set_only_while_it_holds_the_folders_lock() {
    let rig = Arc::new(sketchface::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
    let mut session = Session::new(registry());
    let a = session.run(&job, &NoProgress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir_all(&out).unwrap();
    // Another run holds the folder: this one waits, writing nothing.
    let held = std::fs::OpenOptions::new().create(true).truncate(false).write(true).open(out.join(".sketchface.lock")).unwrap();
    held.lock().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::scope(|s| {
        let writer = s.spawn(|| {
            let tx = std::sync::Mutex::new(tx);
            write_outputs_waiting(&registry(), &job, &a, &out, &|lock| {
                let _ = tx.lock().map(|t| t.send(lock.to_owned()));
            })
        });
        // The writer says it waits (it found the lock held) before it blocks.
        let lock = rx.recv_timeout(std::time::Duration::from_secs(60)).expect("the writer never said it waits");
        assert_eq!(lock, out.join(".sketchface.lock"));
        // And it does wait: a writer that went on would have finished its
        // set (a few hundred ms for the demo) while the lock is still held.
        std::thread::sleep(std::time::Duration::from_millis(1500));
        assert!(!writer.is_finished(), "the writer went on while another run held the folder");
        for f in ["result.obj", "result.glb", "weights.json", "report.json", "report.png"] {
            assert!(!out.join(f).exists(), "{f} written while another run held the folder");
        }
        held.unlock().unwrap();
        writer.join().unwrap().unwrap();
    });
    for f in ["result.obj", "result.glb", "weights.json", "report.json", "report.png"] {
        assert!(out.join(f).is_file(), "{f} missing after the lock was released");
    }
}

#[test]
fn folds_are_marked_red_on_the_final_panel() {
    let rig = Arc::new(sketchface::builtin_rig().unwrap());
    let job = demo::demo_job(Arc::clone(&rig), sketchface::builtin_camera());
    let mut r = Session::new(registry()).run(&job, &NoProgress).unwrap();
    let tris = rig.neutral.topology.triangles();
    let mouth = job.regions.iter().find(|g| g.name == "mouth").unwrap().chain.vertices[0];
    r.distortion.folded = vec![tris.iter().position(|t| t.contains(&mouth)).unwrap() as u32];
    r.distortion.flipped_triangles = 1;
    // The final panel (the right third) has the red marks; the others none.
    let img = report::render(&job, &r);
    let red = |x0: u32, x1: u32| {
        (x0..x1).flat_map(|x| (0..img.height()).map(move |y| (x, y))).filter(|&(x, y)| img.get_pixel(x, y).0 == [255, 30, 30]).count()
    };
    let third = img.width() / 3;
    assert!(red(2 * third, img.width()) > 10, "{} red pixels on the final panel", red(2 * third, img.width()));
    assert_eq!(red(0, 2 * third), 0);
}
