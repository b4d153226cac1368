// A wink with a lopsided smile on the toon head (strokes drawn from a known
// expression, truth.json: `cargo run --release -p sketchface_tools --example
// make_strokes -- examples/toon-wink/job.rhai eyeBlinkLeft=1 ...`).
import "rigs/toon" as rig;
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
