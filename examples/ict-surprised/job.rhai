// A surprised face on ICT-FaceKit: mouth, eyes and brows sketched together
// (one F1 and one F2 over all of them). strokes.svg was drawn from the
// expression in truth.json (crates/sketchface_script/examples/make_strokes.rs).
import "rigs/ict" as rig;
#{
    rig: rig::rig(), camera: rig::camera(),
    lifting_surface: rig::skin(), roi: rig::roi(),
    strokes: "strokes.svg",
    regions: [
        #{ name: "mouth", landmarks: rig::mouth() },
        #{ name: "eye_l", landmarks: rig::eye_l() },
        #{ name: "eye_r", landmarks: rig::eye_r() },
        #{ name: "brow_l", landmarks: rig::brow_l() },
        #{ name: "brow_r", landmarks: rig::brow_r() },
    ],
    strategy: "correspond.fast",
}
