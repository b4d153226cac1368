//! Writing one OBJ file, atomically.

use std::path::Path;

use sketchface_core::{Error, Result, Topology, Vec3};

/// Writes positions (#V) with the topology's polygon faces and texture
/// coordinates as an OBJ file. Coordinates are written as the shortest
/// decimal that reads back to the same `f32`.
///
/// # Errors
/// [`Error::Io`]; nothing is left at `path` on failure.
pub fn write_obj(path: &Path, name: &str, positions: &[Vec3], topology: &Topology) -> Result<()> {
    sketchface_core::atomic::write_atomic(path, |w| write_obj_to(w, path, name, positions, topology))
}

/// The OBJ text of a mesh, in memory.
///
/// # Errors
/// Never in practice (writing to memory); the signature shares the writer.
pub fn obj_bytes(name: &str, positions: &[Vec3], topology: &Topology) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    write_obj_to(&mut out, Path::new("<memory>"), name, positions, topology)?;
    Ok(out)
}

fn write_obj_to(w: &mut dyn std::io::Write, path: &Path, name: &str, positions: &[Vec3], topology: &Topology) -> Result<()> {
    {
        let io = |e| Error::io(path, "cannot write", e);
        writeln!(w, "# written by sketchface {}", env!("CARGO_PKG_VERSION")).map_err(io)?;
        writeln!(w, "o {name}").map_err(io)?;
        for p in positions {
            writeln!(w, "v {} {} {}", p.x as f32, p.y as f32, p.z as f32).map_err(io)?;
        }
        let uv = topology.uv();
        if let Some(uv) = uv {
            for c in &uv.coords {
                writeln!(w, "vt {} {}", c[0], c[1]).map_err(io)?;
            }
        }
        let mut corner = 0usize;
        for face in topology.faces() {
            w.write_all(b"f").map_err(io)?;
            for &v in face {
                match uv {
                    Some(uv) => write!(w, " {}/{}", v + 1, uv.corner_uv[corner] + 1),
                    None => write!(w, " {}", v + 1),
                }
                .map_err(io)?;
                corner += 1;
            }
            w.write_all(b"\n").map_err(io)?;
        }
        Ok(())
    }
}
