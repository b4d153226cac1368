use std::collections::HashMap;

use super::*;

fn rig() -> Rig {
    builtin_rig().unwrap()
}

fn centroid(p: &[Vec3], idx: &[u32]) -> Vec3 {
    idx.iter().map(|&i| p[i as usize]).sum::<Vec3>() / idx.len() as f64
}

#[test]
fn a_few_thousand_vertices_on_a_closed_oriented_manifold() {
    let rig = rig();
    let n = rig.vertex_count();
    assert!((3000..12000).contains(&n), "{n} vertices");
    // Every directed edge once, and its reverse once: closed and consistently oriented.
    let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
    for f in rig.neutral.topology.faces() {
        for k in 0..f.len() {
            *directed.entry((f[k], f[(k + 1) % f.len()])).or_default() += 1;
        }
    }
    for (&(a, b), &c) in &directed {
        assert_eq!(c, 1, "edge {a}->{b} used {c} times");
        assert_eq!(directed.get(&(b, a)), Some(&1), "edge {a}->{b} has no opposite: a hole or a flip");
    }
    let edges = directed.len() / 2;
    let euler = n as i64 - edges as i64 + rig.neutral.topology.face_count() as i64;
    assert_eq!(euler, 2, "a closed genus-0 surface");
    // Every vertex is used.
    let mut used = vec![false; n];
    for &v in rig.neutral.topology.face_indices() {
        used[v as usize] = true;
    }
    assert!(used.iter().all(|&u| u));
}

#[test]
fn normals_point_outward_and_the_nose_leads() {
    let rig = rig();
    let p = &rig.neutral.positions;
    let normals = rig.neutral.vertex_normals();
    let c = p.iter().sum::<Vec3>() / p.len() as f64;
    let skin = &rig.groups["skin"];
    let outward = skin.iter().filter(|&&v| normals[v as usize].dot(&(p[v as usize] - c)) > 0.0).count();
    assert!(outward as f64 > 0.97 * skin.len() as f64, "{outward} of {} skin normals point outward", skin.len());
    // The nose tip is the frontmost point, on the midline, between eyes and mouth.
    let tip = (0..p.len()).max_by(|&a, &b| p[a].z.total_cmp(&p[b].z)).unwrap();
    assert!(p[tip].x.abs() < 0.2, "{:?}", p[tip]);
    let eyes = centroid(p, &rig.landmarks["eye_l"].vertices);
    let mouth = centroid(p, &rig.landmarks["mouth"].vertices);
    assert!(mouth.y < p[tip].y && p[tip].y < eyes.y);
    let brow = centroid(p, &rig.landmarks["brow_l"].vertices);
    assert!(brow.y > eyes.y + 1.0);
}

#[test]
fn landmark_chains_are_edge_paths_on_the_face_and_mirror_each_other() {
    let rig = rig();
    let (off, nb) = rig.neutral.topology.vertex_neighbors();
    let adjacent = |a: u32, b: u32| nb[off[a as usize] as usize..off[a as usize + 1] as usize].contains(&b);
    for (name, set) in &rig.landmarks {
        let v = &set.vertices;
        let pairs = if set.closed { v.len() } else { v.len() - 1 };
        for k in 0..pairs {
            assert!(adjacent(v[k], v[(k + 1) % v.len()]), "{name}: {} and {} are not joined by an edge", v[k], v[(k + 1) % v.len()]);
        }
        assert!(v.len() >= 8, "{name} has {} vertices", v.len());
    }
    assert!(rig.landmarks["mouth"].closed && rig.landmarks["eye_l"].closed && !rig.landmarks["brow_l"].closed);
    let p = &rig.neutral.positions;
    let corners = &rig.landmarks["mouth"].corners;
    assert_eq!(corners.len(), 2);
    assert!(p[corners[0] as usize].x < 0.0 && p[corners[1] as usize].x > 0.0, "corners: character's right then left");
    // The corners are the mouth's widest points.
    let xs: Vec<f64> = rig.landmarks["mouth"].vertices.iter().map(|&v| p[v as usize].x).collect();
    assert!((xs.iter().cloned().fold(f64::MIN, f64::max) - p[corners[1] as usize].x).abs() < 0.05);
    assert!((xs.iter().cloned().fold(f64::MAX, f64::min) - p[corners[0] as usize].x).abs() < 0.05);
    // Left (+x) and right chains mirror each other.
    for (l, r) in [("eye_l", "eye_r"), ("brow_l", "brow_r")] {
        let (cl, cr) = (centroid(p, &rig.landmarks[l].vertices), centroid(p, &rig.landmarks[r].vertices));
        assert!(cl.x > 1.0 && (cl.x + cr.x).abs() < 1e-9 && (cl.y - cr.y).abs() < 1e-9, "{l} {cl:?} vs {r} {cr:?}");
    }
    // Chains run left to right in the image along their top.
    let brow: Vec<f64> = rig.landmarks["brow_r"].vertices.iter().map(|&v| p[v as usize].x).collect();
    assert!(brow.windows(2).all(|w| w[0] < w[1]));
}

#[test]
fn every_required_shape_exists_and_moves_what_its_name_says() {
    let rig = rig();
    let names = rig.shape_names();
    for want in [
        "jawOpen",
        "mouthSmile_L",
        "mouthSmile_R",
        "mouthFrown_L",
        "mouthFrown_R",
        "mouthPucker",
        "mouthWide",
        "eyeBlink_L",
        "eyeBlink_R",
        "browUp_L",
        "browUp_R",
        "browDown_L",
        "browDown_R",
    ] {
        assert!(names.contains(&want), "missing {want}");
    }
    let n = &rig.neutral.positions;
    let shape = |name: &str| rig.shape_positions(rig.shape_index(name).unwrap());
    let lm = |name: &str| rig.landmarks[name].vertices.clone();
    let [cr, cl] = [rig.landmarks["mouth"].corners[0] as usize, rig.landmarks["mouth"].corners[1] as usize];

    let jaw = shape("jawOpen");
    let low = lm("mouth").into_iter().min_by(|&a, &b| n[a as usize].y.total_cmp(&n[b as usize].y)).unwrap() as usize;
    assert!(n[low].y - jaw[low].y > 1.5, "the lower lip drops: {}", n[low].y - jaw[low].y);
    let top = lm("mouth").into_iter().max_by(|&a, &b| n[a as usize].y.total_cmp(&n[b as usize].y)).unwrap() as usize;
    assert!((jaw[top] - n[top]).norm() < 0.05, "the upper lip stays");
    assert!((centroid(&jaw, &lm("eye_l")) - centroid(n, &lm("eye_l"))).norm() < 1e-6, "the eyes stay");

    for (name, corner, sx) in [("mouthSmile_L", cl, 1.0), ("mouthSmile_R", cr, -1.0)] {
        let s = shape(name);
        let d = s[corner] - n[corner];
        assert!(d.y > 0.4 && sx * d.x > 0.3, "{name} moves its corner up and out: {d:?}");
        let other = if corner == cl { cr } else { cl };
        assert!((s[other] - n[other]).norm() < 0.02, "{name} leaves the other corner");
    }
    for (name, corner) in [("mouthFrown_L", cl), ("mouthFrown_R", cr)] {
        assert!(shape(name)[corner].y - n[corner].y < -0.4, "{name} moves its corner down");
    }
    let wide = shape("mouthWide");
    assert!(wide[cl].x - wide[cr].x > n[cl].x - n[cr].x + 1.0);
    let pucker = shape("mouthPucker");
    assert!(pucker[cl].x - pucker[cr].x < n[cl].x - n[cr].x - 0.5);
    assert!(centroid(&pucker, &lm("mouth")).z > centroid(n, &lm("mouth")).z + 0.3);

    for (name, eye) in [("eyeBlink_L", "eye_l"), ("eyeBlink_R", "eye_r")] {
        let s = shape(name);
        // Area of the lid opening seen from the front (shoelace).
        let h = |p: &[Vec3]| {
            let v = lm(eye);
            (0..v.len())
                .map(|k| {
                    let (a, b) = (p[v[k] as usize], p[v[(k + 1) % v.len()] as usize]);
                    a.x * b.y - b.x * a.y
                })
                .sum::<f64>()
                .abs()
                / 2.0
        };
        assert!(h(&s) < 0.12 * h(n), "{name} closes {eye}: area {} -> {}", h(n), h(&s));
    }
    for (name, brow, other, up) in [
        ("browUp_L", "brow_l", "brow_r", true),
        ("browUp_R", "brow_r", "brow_l", true),
        ("browDown_L", "brow_l", "brow_r", false),
        ("browDown_R", "brow_r", "brow_l", false),
    ] {
        let s = shape(name);
        let dy = centroid(&s, &lm(brow)).y - centroid(n, &lm(brow)).y;
        assert!(if up { dy > 0.35 } else { dy < -0.3 }, "{name}: {dy}");
        assert!((centroid(&s, &lm(other)) - centroid(n, &lm(other))).norm() < 0.03, "{name} leaves {other}");
    }
}

#[test]
fn shapes_are_local_and_flip_no_triangle() {
    let rig = rig();
    let tris = rig.neutral.topology.triangles();
    let n = &rig.neutral.positions;
    let normal = |p: &[Vec3], t: &[u32; 3]| (p[t[1] as usize] - p[t[0] as usize]).cross(&(p[t[2] as usize] - p[t[0] as usize]));
    for (k, s) in rig.shapes.iter().enumerate() {
        let p = rig.shape_positions(k);
        let flipped = tris.iter().filter(|t| normal(n, t).dot(&normal(&p, t)) <= 0.0).count();
        assert_eq!(flipped, 0, "{} flips {flipped} triangles", s.name);
        let stats = s.stats();
        assert!(stats.moved_vertices < rig.vertex_count() / 2, "{} moves {} vertices", s.name, stats.moved_vertices);
        assert!((0.3..4.0).contains(&stats.max_displacement), "{}: {}", s.name, stats.max_displacement);
    }
}

#[test]
fn the_camera_frames_the_face() {
    let rig = rig();
    let cam = builtin_camera();
    for (name, set) in &rig.landmarks {
        for &v in &set.vertices {
            let (px, depth) = cam.project(&rig.neutral.positions[v as usize]);
            assert!(depth > 0.0 && (150.0..874.0).contains(&px.x) && (150.0..874.0).contains(&px.y), "{name}: {px:?}");
        }
    }
    assert_eq!(builtin_rig().unwrap().neutral.positions, rig.neutral.positions, "deterministic");
}
