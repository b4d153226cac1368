//! The real rig: ICT-FaceKit (26,719 vertices, 57 shapes), from
//! `../shared/data/ict-facekit` or `SKETCHFACE_ICT_DIR`.

mod support;

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

fn options() -> RigReadOptions {
    RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() }
}

#[test]
fn ict_loads_as_57_shapes_and_round_trips_through_glb_within_f32_precision() {
    let Some(dir) = support::ict_dir() else { return };
    let registry = sketchface::App::default().registry().clone();
    let rig = sketchface::load_rig(&registry, dir.to_str().unwrap(), &options(), &NoProgress).unwrap();
    assert_eq!(rig.vertex_count(), 26_719);
    assert_eq!(rig.neutral.topology.face_count(), 26_384);
    assert_eq!(rig.shapes.len(), 57);
    let jaw = &rig.shapes[rig.shape_index("jawOpen").unwrap()];
    assert!((17_000..20_000).contains(&jaw.indices().len()), "{}", jaw.indices().len());
    assert!((jaw.stats().max_displacement - 4.2).abs() < 0.05);
    assert!(rig.heap_bytes() < 60_000_000, "{} bytes", rig.heap_bytes());

    let tmp = tempfile::tempdir().unwrap();
    let glb = tmp.path().join("ict.glb");
    sketchface::save_rig(&registry, &rig, &glb, &NoProgress).unwrap();
    let back = sketchface::load_rig(&registry, glb.to_str().unwrap(), &RigReadOptions::default(), &NoProgress).unwrap();
    assert_eq!(back.shape_names(), rig.shape_names());

    // Every vertex of every shape against the original OBJ file.
    let max = rig.neutral.positions.iter().flat_map(|p| p.iter().map(|c| c.abs())).fold(0.0, f64::max);
    let tol = 2.0 * f32::EPSILON as f64 * max;
    let mut worst = 0.0f64;
    for (k, shape) in back.shapes.iter().enumerate() {
        let original = sketchface_io_obj::read_obj(&dir.join(format!("{}.obj", shape.name))).unwrap().mesh.positions;
        let got = back.shape_positions(k);
        for (a, b) in got.iter().zip(&original) {
            worst = worst.max((a - b).amax());
        }
    }
    let neutral = sketchface_io_obj::read_obj(&dir.join("generic_neutral_mesh.obj")).unwrap().mesh.positions;
    for (a, b) in back.neutral.positions.iter().zip(&neutral) {
        worst = worst.max((a - b).amax());
    }
    assert!(worst <= tol, "largest coordinate error {worst} > {tol}");

    let report = support::validate_gltf(&glb);
    assert_eq!(report.errors, 0, "glTF validator on the ICT glb: {:?}", report.messages);
}

#[test]
fn ict_cli_info_reports_the_shapes() {
    let Some(dir) = support::ict_dir() else { return };
    let out = support::sketchface(&["info", dir.to_str().unwrap(), "--neutral", "generic_neutral_mesh.obj", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["vertices"], 26_719);
    assert_eq!(v["faces"], 26_384);
    assert_eq!(v["shapes"].as_array().unwrap().len(), 57);
    let out = support::sketchface(&["info", dir.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("generic_neutral_mesh.obj"), "the error lists the OBJ files");
}
