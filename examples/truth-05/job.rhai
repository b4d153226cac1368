// Truth example 5: strokes drawn from a known expression in truth.json, from a random
// start, in a random direction, with 0.5 px jitter
// (crates/sketchface_tools/examples/make_truth_set.rs).
import "rigs/ict" as rig;
#{
    rig: rig::rig(), camera: rig::camera(),
    lifting_surface: rig::skin(), roi: rig::roi(),
    strokes: "strokes.svg",
    regions: [
        #{ name: "mouth", landmarks: rig::mouth() },
    ],
}
