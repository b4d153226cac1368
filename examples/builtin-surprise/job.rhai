// The demo as a job script: the built-in rig, strokes exaggerated past what
// its blendshapes reach (strokes.svg is what `sketchface demo` writes).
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
    strategy: "correspond.fast", beta: 0.01, alpha: 0.1, deformer: "deform.lse", depth: "rays",
}
