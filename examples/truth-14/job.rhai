// Truth example 14: strokes drawn from an exaggerated expression (weights beyond 1) in truth.json, from a random
// start, in a random direction, with 0.5 px jitter
// (crates/sketchface_tools/examples/make_truth_set.rs).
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
}
