//! Load a rig (a glb, an OBJ folder, or `builtin`) and look at it:
//! `cargo run -p sketchface --example load_rig -- [RIG]`.

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).unwrap_or_else(|| sketchface::BUILTIN.to_owned());
    let app = sketchface::App::default();
    let rig = app.load_rig(&path, &RigReadOptions::default(), &NoProgress)?;
    println!("{}: {} vertices, {} shapes, in {} ({:?})", rig.name, rig.vertex_count(), rig.shapes.len(), rig.unit, rig.unit_source);
    for (name, set) in &rig.landmarks {
        println!("  landmarks {name}: {} vertices{}", set.vertices.len(), if set.closed { ", closed" } else { "" });
    }
    // A pose: every shape at a quarter.
    let posed = rig.evaluate(&vec![0.25; rig.shapes.len()]);
    let moved = posed.iter().zip(&rig.neutral.positions).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max);
    println!("all shapes at 0.25 move a vertex by up to {moved:.3} {}", rig.unit);
    Ok(())
}
