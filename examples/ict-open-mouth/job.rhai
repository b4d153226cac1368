// A mouth job on ICT-FaceKit; strokes.svg was drawn from the expression in
// truth.json (crates/sketchface_script/examples/make_strokes.rs).
import "rigs/ict" as rig;
#{
    rig: rig::rig(), camera: rig::camera(),
    lifting_surface: rig::skin(), roi: rig::roi(),
    strokes: "strokes.svg",
    regions: [ #{ name: "mouth", landmarks: rig::mouth() } ],
    strategy: "correspond.fast",
}
