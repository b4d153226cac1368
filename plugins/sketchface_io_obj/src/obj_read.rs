//! Reading one OBJ file with tobj, keeping the file's vertex order.

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use sketchface_core::mesh::UvLayout;
use sketchface_core::{Error, Mesh, Result, Topology, Vec3};

/// One parsed OBJ file.
#[derive(Clone, Debug)]
pub struct ObjMesh {
    /// Positions in file order, polygon faces, texture coordinates.
    pub mesh: Mesh,
}

/// The keyword of a line (first whitespace-separated token).
fn keyword(line: &[u8]) -> &[u8] {
    let start = line.iter().position(|b| !b.is_ascii_whitespace()).unwrap_or(line.len());
    let rest = &line[start..];
    let end = rest.iter().position(|b| b.is_ascii_whitespace()).unwrap_or(rest.len());
    &rest[..end]
}

fn lines(bytes: &[u8]) -> impl Iterator<Item = (usize, &[u8])> {
    bytes.split(|&b| b == b'\n').enumerate().map(|(i, l)| (i + 1, l))
}

/// Reads an OBJ file: positions in file order, faces as polygons, and
/// per-corner texture coordinates where every face has them.
///
/// # Errors
/// [`Error::Io`] if unreadable; [`Error::Parse`] with the line for empty,
/// binary, truncated or malformed content; [`Error::NonFinite`] for NaN or
/// infinite coordinates.
pub fn read_obj(path: &Path) -> Result<ObjMesh> {
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, "cannot read", e))?;
    if let Err(e) = std::str::from_utf8(&bytes) {
        let line = 1 + bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count();
        return Err(Error::parse(
            path,
            Some(line),
            "not a text OBJ file (the bytes are not UTF-8 text)",
            "export the mesh as Wavefront OBJ text; binary or compressed files are not OBJ",
        ));
    }

    // One pass: count vertices, drop the lines that would split the file
    // into several objects (each re-indexed by tobj).
    let mut vertex_count = 0usize;
    let mut body = Vec::with_capacity(bytes.len());
    for (_, line) in lines(&bytes) {
        match keyword(line) {
            b"v" => vertex_count += 1,
            b"o" | b"g" | b"usemtl" | b"mtllib" => continue,
            _ => {}
        }
        body.extend_from_slice(line);
        body.push(b'\n');
    }
    if vertex_count == 0 {
        return Err(Error::parse(
            path,
            None,
            if bytes.iter().all(u8::is_ascii_whitespace) { "the file is empty" } else { "no vertex (`v`) lines" },
            "export the mesh as Wavefront OBJ with its vertices",
        ));
    }
    // The leading element lists every vertex in file order, so tobj's
    // first-use re-indexing is the identity.
    let mut prelude = String::with_capacity(vertex_count * 7 + 4);
    prelude.push('l');
    for v in 1..=vertex_count {
        let _ = write!(prelude, " {v}");
    }
    prelude.push('\n');
    let mut buf = prelude.into_bytes();
    buf.extend_from_slice(&body);
    drop(body);

    let options = tobj::LoadOptions { single_index: false, triangulate: false, ignore_points: false, ignore_lines: false };
    let (models, _) =
        tobj::load_obj_buf(&mut &buf[..], &options, |_| Ok(Default::default())).map_err(|e| locate(path, &bytes, vertex_count, e))?;
    drop(buf);
    let Some(model) = models.into_iter().next() else {
        return Err(Error::parse(path, None, "no mesh in the file", "export the mesh as Wavefront OBJ"));
    };
    let mut m = model.mesh;
    let n = vertex_count;
    if m.face_arities.is_empty() {
        // tobj leaves the arities empty when every element is a triangle.
        m.face_arities = vec![3; m.indices.len() / 3];
    }
    if m.positions.len() != 3 * n || m.face_arities.first().copied() != Some(n as u32) || m.indices.len() < n {
        return Err(Error::parse(path, None, "vertex order could not be kept while parsing", "report this bug with the file"));
    }
    let positions: Vec<Vec3> = m.positions.chunks_exact(3).map(|c| Vec3::new(c[0] as f64, c[1] as f64, c[2] as f64)).collect();
    if let Some(v) = sketchface_core::mesh::first_non_finite(&positions) {
        let line = lines(&bytes).filter(|(_, l)| keyword(l) == b"v").nth(v).map(|(i, _)| i);
        return Err(Error::NonFinite {
            path: path.to_owned(),
            line,
            vertex: v,
            value: format!("{:?}", [positions[v].x, positions[v].y, positions[v].z]),
        });
    }
    let face_sizes = &m.face_arities[1..];
    if face_sizes.is_empty() {
        return Err(Error::parse(path, None, format!("{n} vertices but no faces"), "export the mesh with its faces"));
    }
    if let Some(f) = face_sizes.iter().position(|&k| k < 3) {
        let line = lines(&bytes).filter(|(_, l)| matches!(keyword(l), b"f" | b"l")).nth(f).map(|(i, _)| i);
        return Err(Error::parse(
            path,
            line,
            format!("element {f} has {} corners: points and lines are not faces", face_sizes[f]),
            "remove `l` lines and faces with fewer than 3 corners",
        ));
    }
    let indices = m.indices[n..].to_vec();
    let uv = (m.texcoord_indices.len() == m.indices.len() && !m.texcoords.is_empty()).then(|| UvLayout {
        coords: m.texcoords.chunks_exact(2).map(|c| [c[0], c[1]]).collect(),
        corner_uv: m.texcoord_indices[n..].to_vec(),
    });
    let ctx = path.display().to_string();
    let topology = Topology::from_polygons(&ctx, n, face_sizes, indices, uv)?;
    Ok(ObjMesh { mesh: Mesh::new(&ctx, positions, Arc::new(topology))? })
}

/// Turns a tobj error (which has no position) into one naming the first
/// offending line of the file.
fn locate(path: &Path, bytes: &[u8], vertex_count: usize, e: tobj::LoadError) -> Error {
    use tobj::LoadError as L;
    let parses_floats = |l: &[u8], n: usize| {
        let s = String::from_utf8_lossy(l);
        let toks: Vec<&str> = s.split_whitespace().skip(1).collect();
        toks.len() >= n && toks[..n].iter().all(|t| t.parse::<f32>().is_ok())
    };
    let face_ok = |l: &[u8], before: usize| {
        let s = String::from_utf8_lossy(l);
        s.split_whitespace().skip(1).all(|t| {
            let v = t.split('/').next().unwrap_or("");
            match v.parse::<i64>() {
                Ok(i) if i > 0 => (i as usize) <= vertex_count,
                Ok(i) if i < 0 => (i.unsigned_abs() as usize) <= before,
                _ => false,
            }
        })
    };
    let find = |kw: &[u8], ok: &dyn Fn(&[u8], usize) -> bool| {
        let mut seen_v = 0;
        for (i, l) in lines(bytes) {
            let k = keyword(l);
            if k == b"v" {
                seen_v += 1;
            }
            if k == kw && !ok(l, seen_v) {
                return Some((i, String::from_utf8_lossy(l).trim().chars().take(80).collect::<String>()));
            }
        }
        None
    };
    let (what, fix, hit) = match e {
        L::PositionParseError | L::ScalingByZeroError | L::ColorParseError => (
            "a vertex line does not hold 3 numbers",
            "every `v` line needs x y z (optionally w or r g b); the file may be truncated or garbled",
            find(b"v", &|l, _| parses_floats(l, 3)),
        ),
        L::TexcoordParseError => {
            ("a texture coordinate line does not hold 2 numbers", "every `vt` line needs u v", find(b"vt", &|l, _| parses_floats(l, 2)))
        }
        L::NormalParseError => {
            ("a normal line does not hold 3 numbers", "every `vn` line needs x y z", find(b"vn", &|l, _| parses_floats(l, 3)))
        }
        L::FaceParseError | L::FaceVertexOutOfBounds => (
            "a face refers to a vertex that does not exist or is not a number",
            "face indices are 1-based (or negative, relative) and must not exceed the vertex count; the file may be truncated",
            find(b"f", &face_ok),
        ),
        L::FaceTexCoordOutOfBounds | L::FaceNormalOutOfBounds | L::FaceColorOutOfBounds => (
            "a face refers to a texture coordinate or normal that does not exist",
            "check the `f v/vt/vn` indices; the file may be truncated",
            None,
        ),
        _ => ("the file could not be parsed", "export the mesh as Wavefront OBJ text", None),
    };
    match hit {
        Some((line, text)) => Error::parse(path, Some(line), format!("{what}: `{text}`"), fix),
        None => Error::parse(path, None, format!("{what} ({e})"), fix),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    const TWO_OBJECTS: &str = "mtllib x.mtl\no first\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nvt 1 0\nvt 1 1\nvt 0 1\no second\nv 5 5 5\nusemtl M\nf 4/4 3/3 2/2 1/1\ng g2\nf 1 2 5\n";

    #[test]
    fn vertex_order_is_file_order_across_objects_and_unused_vertices_stay() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "a.obj", &format!("{TWO_OBJECTS}v 9 9 9\n"));
        let m = read_obj(&p).unwrap().mesh;
        assert_eq!(m.vertex_count(), 6);
        assert_eq!(m.positions[4], Vec3::new(5.0, 5.0, 5.0));
        assert_eq!(m.positions[5], Vec3::new(9.0, 9.0, 9.0), "an unreferenced vertex keeps its index");
        assert_eq!(m.topology.face(0), &[3, 2, 1, 0]);
        assert_eq!(m.topology.face(1), &[0, 1, 4]);
    }

    #[test]
    fn texture_coordinates_follow_the_corners() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "a.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nvt 0.5 0.25\nvt 1 0\nf 1/2 2/1 3/2\n");
        let m = read_obj(&p).unwrap().mesh;
        let uv = m.topology.uv().unwrap();
        let corners: Vec<[f32; 2]> = uv.corner_uv.iter().map(|&i| uv.coords[i as usize]).collect();
        assert_eq!(corners, vec![[1.0, 0.0], [0.5, 0.25], [1.0, 0.0]]);
    }

    #[test]
    fn relative_indices_resolve() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(dir.path(), "a.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\nv 0 0 1\nf -4 -3 -1\n");
        let m = read_obj(&p).unwrap().mesh;
        assert_eq!(m.topology.face(0), &[0, 1, 2]);
        assert_eq!(m.topology.face(1), &[0, 1, 3]);
    }

    #[test]
    fn bad_files_name_the_line() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("empty.obj", "", "empty"),
            ("words.obj", "hello\n", "no vertex"),
            ("badv.obj", "v 0 0 0\nv 1 zero 0\nv 0 1 0\nf 1 2 3\n", "badv.obj:2: a vertex line"),
            ("trunc.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 4\n", "trunc.obj:5: a face refers"),
            ("nan.obj", "v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "nan.obj:2: vertex 1 has a non-finite"),
            ("inf.obj", "# c\nv 0 0 0\nv 1 0 0\nv 0 inf 0\nf 1 2 3\n", "inf.obj:4: vertex 2"),
            ("line.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nl 1 2\n", "line.obj:5: element 1 has 2 corners"),
            ("nofaces.obj", "v 0 0 0\n", "no faces"),
        ];
        for (name, text, want) in cases {
            let p = write(dir.path(), name, text);
            let e = read_obj(&p).unwrap_err().to_string();
            assert!(e.contains(want), "{name}: {e}");
            assert!(e.contains("fix:"), "{name}: {e}");
        }
        let p = dir.path().join("bin.obj");
        std::fs::write(&p, [b'v', b' ', 0xff, 0xfe, 0x00, b'\n']).unwrap();
        assert!(read_obj(&p).unwrap_err().to_string().contains("not a text OBJ"));
        let e = read_obj(&dir.path().join("missing.obj")).unwrap_err().to_string();
        assert!(e.contains("missing.obj: cannot read"), "{e}");
    }
}
