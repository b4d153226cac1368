// The built-in rig (generated in code): its regions, camera and surfaces.
// Region names are shared with scripts/rigs/ict.rhai; l and r are the
// character's own left (+x) and right.

fn rig() { builtin_rig() }
fn camera() { camera_preset("builtin") }
// Strokes lift onto the skin (not the mouth bag); F2 deforms the front of the head.
fn skin() { group("skin") }
fn roi() { group("face") }

fn mouth() { landmarks("mouth") }   // outer lip loop, corners at the mouth corners
fn eye_l() { landmarks("eye_l") }
fn eye_r() { landmarks("eye_r") }
fn brow_l() { landmarks("brow_l") }
fn brow_r() { landmarks("brow_r") }
