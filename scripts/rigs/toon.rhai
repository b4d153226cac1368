// The toon head (generated in code: crates/sketchface_rig_builtin/src/toon.rs),
// an anime head built as VRoid Studio builds its faces: its regions, camera and
// surfaces. The chains are the generator's own lines, the lines an artist
// draws: the mouth slit's outline, the lid openings, the brow strips' middle
// rows. l and r are the character's own left (+x) and right.

fn rig() { rig("toon") }
fn camera() { camera_preset("toon") }
// Strokes lift onto the skin and the brow strips (never the hair of the
// fringe in front of the brows); F2 deforms the same.
fn skin() { group("skin") }
fn roi() { group("face") }

fn mouth() { landmarks("mouth") }   // the slit's outline, corners at the mouth corners
fn eye_l() { landmarks("eye_l") }
fn eye_r() { landmarks("eye_r") }
fn brow_l() { landmarks("brow_l") }
fn brow_r() { landmarks("brow_r") }
