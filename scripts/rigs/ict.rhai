// ICT-FaceKit (USC ICT, MIT licence): the FaceXModel folder, found by the
// host (SKETCHFACE_ICT_DIR, or ../shared/data/ict-facekit beside the
// checkout). Chains are walked along mesh edges on the face skin between
// the 68 Multi-PIE landmarks of vertex_indices.json. l and r are the
// character's own left and right: the side ICT's _L shapes move, +x.

// idx_to_landmark_verts, in Multi-PIE order.
fn lm() { [1225, 1888, 1052, 367, 1719, 1722, 2199, 1447, 966, 3661, 4390, 3927, 3924, 2608, 3272, 4088, 3443, 268, 493, 1914, 2044, 1401, 3615, 4240, 4114, 2734, 2509, 978, 4527, 4942, 4857, 1140, 2075, 1147, 4269, 3360, 1507, 1542, 1537, 1528, 1518, 1511, 3742, 3751, 3756, 3721, 3725, 3732, 5708, 5695, 2081, 0, 4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841, 5702, 5711, 5533, 6216, 6207, 6470, 5517, 5966] }

fn rig() { ict_rig() }
fn camera() { camera_preset("ict") }
// The skin of the face (vertices 0..9408): strokes lift onto it, F2 deforms it.
fn skin() { range(0, 9409) }
fn roi() { range(0, 9409) }

fn picks(from, count) { let l = lm(); l.extract(from, count) }
fn on_face(chain) { chain.within = range(0, 9409); chain }

// Outer lip loop 48..59, corners at the mouth corners 48 and 54.
fn mouth() { let l = lm(); on_face(loop_with_corners(picks(48, 12), [l[48], l[54]])) }
// Eyes: 36..41 is the character's right eye, 42..47 the left (closed loops).
fn eye_r() { on_face(chain(picks(36, 6), true)) }
fn eye_l() { on_face(chain(picks(42, 6), true)) }
// Brows: 17..21 right, 22..26 left (open).
fn brow_r() { on_face(chain(picks(17, 5), false)) }
fn brow_l() { on_face(chain(picks(22, 5), false)) }
