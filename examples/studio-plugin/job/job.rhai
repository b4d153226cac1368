// The built-in demo job on the studio's own plugins: its correspondence
// strategy and its deformer (src/lib.rs), run by its own binary.
import "rigs/builtin" as rig;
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
    strategy: "studio.even", alpha: 0.1, deformer: "studio.smooth", depth: "rays",
}
