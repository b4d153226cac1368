//! How far F2's correction reaches on ICT (development aid):
//! `cargo run --release -p sketchface_tools --example reach_decay`.
use sketchface::core::progress::NoProgress;
use sketchface::core::{RigReadOptions, Vec3};
use sketchface_deform_lse::{Lse, LseOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::var("SKETCHFACE_ICT_DIR")
        .unwrap_or_else(|_| concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/data/ict-facekit").into());
    let opts = RigReadOptions { neutral: Some("generic_neutral_mesh.obj".into()), ..Default::default() };
    let rig = sketchface::load_rig(&sketchface::App::default().registry().clone(), &dir, &opts, &NoProgress)?;
    // ICT's 68 landmarks from 17 on (brows, eyes, nose, mouth).
    let cons: Vec<u32> = vec![
        268, 493, 1914, 2044, 1401, 3615, 4240, 4114, 2734, 2509, 978, 4527, 4942, 4857, 1140, 2075, 1147, 4269, 3360, 1507, 1542, 1537,
        1528, 1518, 1511, 3742, 3751, 3756, 3721, 3725, 3732, 5708, 5695, 2081, 0, 4275, 6200, 6213, 6346, 6461, 5518, 5957, 5841, 5702,
        5711, 5533, 6216, 6207, 6470, 5517, 5966,
    ];
    let face: Vec<u32> = (0..9409).collect();
    let p = &rig.neutral.positions;
    let mut s = 1u64;
    let mut rnd = || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let targets: Vec<Vec3> = cons.iter().map(|&v| p[v as usize] + 0.2 * Vec3::new(rnd(), rnd(), rnd())).collect();
    let whole = LseOptions { refine: 1, falloff: 0.4, reach: 0.0, precision: sketchface_geometry::Precision::F64, ..Default::default() };
    let lse = Lse::new(&rig.neutral.topology, p, &cons, Some(&face), &whole)?;
    let out = lse.solve(p, &targets)?;
    for reach in [4.0, 6.0, 8.0, 10.0] {
        for precision in [sketchface_geometry::Precision::F64, sketchface_geometry::Precision::Auto] {
            let t = std::time::Instant::now();
            let trimmed = Lse::new(&rig.neutral.topology, p, &cons, Some(&face), &LseOptions { reach, precision, ..whole.clone() })?;
            let prep = t.elapsed();
            let t = std::time::Instant::now();
            let o = trimmed.solve(p, &targets)?;
            let solve = t.elapsed();
            let diff = o.iter().zip(&out).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
            println!(
                "reach {reach:4.1} falloffs, {precision:?}: {} free, prepare {prep:.1?}, solve {solve:.1?}, largest difference from the whole ROI {diff:.2e} cm",
                trimmed.partition().free.len()
            );
        }
    }
    let moved: Vec<f64> = out.iter().zip(p).map(|(a, b)| (a - b).norm()).collect();
    let largest = moved.iter().copied().fold(0.0, f64::max);
    let dist: Vec<f64> = p.iter().map(|x| cons.iter().map(|&c| (p[c as usize] - x).norm()).fold(f64::INFINITY, f64::min)).collect();
    println!("largest move {largest:.4} cm; largest move beyond a distance from every landmark, relative:");
    for d in [0.5, 1.0, 1.5, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0] {
        let beyond = (0..9409).filter(|&i| dist[i] > d).map(|i| moved[i]).fold(0.0, f64::max);
        let count = (0..9409).filter(|&i| dist[i] <= d).count();
        println!("  {d:4.1} cm ({:5.1} falloffs): {:.2e}   vertices within: {count}", d / 0.4, beyond / largest);
    }
    Ok(())
}
