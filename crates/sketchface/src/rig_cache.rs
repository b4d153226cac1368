//! A prepared-rig cache: a rig read from a folder of OBJ files (ICT's 58
//! files take 0.8 s to parse) is kept as one binary file, and read back
//! from it while the folder is unchanged.
//!
//! - Where: `SKETCHFACE_CACHE_DIR`, else `$XDG_CACHE_HOME/sketchface`, else
//!   `~/.cache/sketchface`; one `rigs/<key>.rig` per rig and read options.
//! - When it is stale: the key hashes the folder's canonical path, the name,
//!   size and modification time of every file in it, the read options and
//!   this build ([`build_id`]: [`READER_FORMAT`] and a hash, made by
//!   `build.rs`, of every source file that decides how a rig is parsed and
//!   of Cargo.lock), so any edit, added or removed file, or another build of
//!   the readers makes another key (the old file is just not read again).
//!   The build is also written into the file and checked when it is read.
//! - Off: `SKETCHFACE_RIG_CACHE=off` (or `0`, `false`).
//! - What it holds is exactly the rig as read (positions in `f64`, deltas in
//!   `f32`, faces, texture coordinates, landmarks, groups, name, unit and
//!   where the unit came from); reading it builds the rig again through
//!   [`Rig::new`], so the derived data (length scale, weld) is the same.
//! - A cache file that cannot be read or written is ignored: the rig is
//!   read from its files, as without a cache.
//! - It keeps the [`KEEP`] most recently used rigs: a file is marked used
//!   when it is read, and writing a new one removes the oldest beyond that
//!   (rigs in temporary folders, or edited many times, do not pile up).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use sketchface_core::mesh::UvLayout;
use sketchface_core::{LengthUnit, Mesh, Rig, RigReadOptions, Shape, Topology, UnitSource, Vec3};

const MAGIC: &[u8; 8] = b"SFRIG\x00\x00\x02";

/// The layout of a cached rig and what the readers put in it: raise it when
/// a reader's output changes in a way its sources' hash would not show.
pub const READER_FORMAT: u32 = 2;

/// This build of the rig readers: [`READER_FORMAT`] and the hash of their
/// sources.
pub fn build_id() -> String {
    format!("format {READER_FORMAT}, readers {}", env!("SKETCHFACE_READER_SOURCES"))
}

/// Where [`dir`] puts the cache when set (tests: a folder of their own).
static DIR: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();

/// Puts this process's cache in `folder`, before any environment variable
/// (the test suite's own folder); the first call wins.
pub fn use_dir(folder: PathBuf) {
    let _ = DIR.set(folder);
}

/// How many cached rigs are kept.
pub const KEEP: usize = 8;

/// Marks a cache file as just used (its modification time), so pruning
/// keeps it.
pub fn touch(file: &Path) {
    if let Ok(f) = std::fs::File::options().append(true).open(file) {
        let _ = f.set_modified(std::time::SystemTime::now());
    }
}

/// Removes all but the [`KEEP`] most recently used cache files beside
/// `file` (best effort).
pub fn prune(file: &Path) {
    let Some(folder) = file.parent() else { return };
    let Ok(entries) = std::fs::read_dir(folder) else { return };
    let mut rigs: Vec<(std::time::SystemTime, PathBuf)> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "rig"))
        .filter_map(|p| Some((std::fs::metadata(&p).ok()?.modified().ok()?, p)))
        .collect();
    rigs.sort_by_key(|r| std::cmp::Reverse(r.0));
    for (_, p) in rigs.into_iter().skip(KEEP) {
        let _ = std::fs::remove_file(p);
    }
}

/// Whether the cache is on (`SKETCHFACE_RIG_CACHE` is not `off`, `0` or
/// `false`).
pub fn enabled() -> bool {
    !matches!(std::env::var("SKETCHFACE_RIG_CACHE").ok().as_deref().map(str::to_ascii_lowercase).as_deref(), Some("off" | "0" | "false"))
}

/// The cache folder.
pub fn dir() -> Option<PathBuf> {
    if let Some(d) = DIR.get() {
        return Some(d.clone());
    }
    if let Some(d) = std::env::var_os("SKETCHFACE_CACHE_DIR") {
        return Some(PathBuf::from(d));
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME").filter(|d| !d.is_empty()) {
        return Some(PathBuf::from(d).join("sketchface"));
    }
    std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache").join("sketchface"))
}

/// FNV-1a, 64 bits: stable across builds and platforms.
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x100_0000_01b3);
        }
        // A separator, so ("ab", "c") and ("a", "bc") differ.
        self.0 ^= 0xff;
        self.0 = self.0.wrapping_mul(0x100_0000_01b3);
    }
}

/// The cache file for a rig folder read with `options`, or `None` when the
/// folder cannot be listed.
pub fn path_for(folder: &Path, options: &RigReadOptions) -> Option<PathBuf> {
    path_for_build(folder, options, &build_id())
}

/// [`path_for`] as the build `build` (a [`build_id`]) would name it: two
/// builds of the readers never share a cache file.
pub fn path_for_build(folder: &Path, options: &RigReadOptions, build: &str) -> Option<PathBuf> {
    let canon = folder.canonicalize().ok()?;
    let mut h = Fnv::new();
    h.bytes(MAGIC);
    h.bytes(build.as_bytes());
    h.bytes(canon.to_string_lossy().as_bytes());
    h.bytes(format!("{:?}|{:?}|{:?}", options.neutral, options.delta_epsilon.map(f64::to_bits), options.unit).as_bytes());
    let mut files: Vec<(String, u64, u128)> = std::fs::read_dir(&canon)
        .ok()?
        .filter_map(|e| e.ok())
        .filter_map(|e| {
            let meta = e.metadata().ok()?;
            let modified = meta.modified().ok()?.duration_since(std::time::UNIX_EPOCH).ok()?.as_nanos();
            Some((e.file_name().to_string_lossy().into_owned(), meta.len(), modified))
        })
        .collect();
    files.sort();
    for (name, len, modified) in &files {
        h.bytes(name.as_bytes());
        h.bytes(&len.to_le_bytes());
        h.bytes(&modified.to_le_bytes());
    }
    Some(dir()?.join("rigs").join(format!("{:016x}.rig", h.0)))
}

struct Writer(Vec<u8>);

impl Writer {
    fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn text(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.0.extend_from_slice(s.as_bytes());
    }
    fn u32s(&mut self, v: &[u32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
    fn f32s(&mut self, v: &[f32]) {
        self.u64(v.len() as u64);
        for x in v {
            self.0.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// The rig as cache bytes.
pub fn encode(rig: &Rig) -> Vec<u8> {
    encode_as(rig, &build_id())
}

/// The rig as cache bytes of build `build` (another build's file, for tests).
pub fn encode_as(rig: &Rig, build: &str) -> Vec<u8> {
    let mut w = Writer(MAGIC.to_vec());
    w.text(build);
    w.text(&rig.name);
    w.text(rig.unit.symbol());
    w.text(match rig.unit_source {
        UnitSource::Declared => "declared",
        UnitSource::Format => "format",
        UnitSource::Guessed => "guessed",
    });
    let p = &rig.neutral.positions;
    w.u64(p.len() as u64);
    for v in p {
        for c in 0..3 {
            w.0.extend_from_slice(&v[c].to_le_bytes());
        }
    }
    let t = &rig.neutral.topology;
    w.u32s(&t.face_sizes());
    w.u32s(t.face_indices());
    match t.uv() {
        Some(uv) => {
            w.u64(1);
            w.f32s(uv.coords.as_flattened());
            w.u32s(&uv.corner_uv);
        }
        None => w.u64(0),
    }
    w.u64(rig.shapes.len() as u64);
    for s in &rig.shapes {
        w.text(&s.name);
        w.u32s(s.indices());
        w.f32s(s.deltas().as_flattened());
    }
    w.text(&serde_json::to_string(&(&rig.landmarks, &rig.groups)).unwrap_or_default());
    w.0
}

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take(&mut self, n: usize) -> Option<&[u8]> {
        if self.0.len() < n {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn len(&mut self, width: usize) -> Option<usize> {
        let n = usize::try_from(self.u64()?).ok()?;
        // Never more than what is left: a damaged length cannot allocate.
        (n.checked_mul(width)? <= self.0.len()).then_some(n)
    }
    fn text(&mut self) -> Option<String> {
        let n = self.len(1)?;
        String::from_utf8(self.take(n)?.to_vec()).ok()
    }
    fn u32s(&mut self) -> Option<Vec<u32>> {
        let n = self.len(4)?;
        Some(self.take(4 * n)?.chunks_exact(4).map(|c| u32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }
    fn f32s(&mut self) -> Option<Vec<f32>> {
        let n = self.len(4)?;
        Some(self.take(4 * n)?.chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect())
    }
}

/// The rig from cache bytes (`None` for anything not written by
/// [`encode`] of this build).
pub fn decode(bytes: &[u8]) -> Option<Rig> {
    let mut r = Reader(bytes);
    if r.take(MAGIC.len())? != MAGIC || r.text()? != build_id() {
        return None;
    }
    let name = r.text()?;
    let unit = LengthUnit::parse(&r.text()?).ok()?;
    let source = match r.text()?.as_str() {
        "declared" => UnitSource::Declared,
        "format" => UnitSource::Format,
        "guessed" => UnitSource::Guessed,
        _ => return None,
    };
    let n = r.len(24)?;
    let raw = r.take(24 * n)?;
    let positions: Vec<Vec3> = raw
        .chunks_exact(24)
        .map(|c| {
            let f = |k: usize| f64::from_le_bytes(c[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
            Vec3::new(f(0), f(1), f(2))
        })
        .collect();
    let sizes = r.u32s()?;
    let indices = r.u32s()?;
    let uv = match r.u64()? {
        0 => None,
        _ => {
            let coords = r.f32s()?.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
            Some(UvLayout { coords, corner_uv: r.u32s()? })
        }
    };
    let topology = Topology::from_polygons("rig cache", n, &sizes, indices, uv).ok()?;
    let mesh = Mesh::new("rig cache", positions, Arc::new(topology)).ok()?;
    let count = r.len(1)?;
    let mut shapes = Vec::with_capacity(count);
    for _ in 0..count {
        let name = r.text()?;
        let idx = r.u32s()?;
        let deltas: Vec<[f32; 3]> = r.f32s()?.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        shapes.push(Shape::from_sparse(name, idx, deltas).ok()?);
    }
    let (landmarks, groups) = serde_json::from_str(&r.text()?).ok()?;
    if !r.0.is_empty() {
        return None;
    }
    Some(Rig::new(name, mesh, shapes, landmarks, groups).ok()?.with_unit(unit, source))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rig_comes_back_from_its_cache_bytes_exactly() {
        let rig = sketchface_rig_builtin::builtin_rig().unwrap().with_unit(LengthUnit::Millimetre, UnitSource::Guessed);
        let back = decode(&encode(&rig)).unwrap();
        assert_eq!(back.name, rig.name);
        assert_eq!((back.unit, back.unit_source), (rig.unit, rig.unit_source));
        assert_eq!(back.neutral.positions, rig.neutral.positions);
        assert_eq!(*back.neutral.topology, *rig.neutral.topology);
        assert_eq!(back.shapes, rig.shapes);
        assert_eq!(back.landmarks, rig.landmarks);
        assert_eq!(back.groups, rig.groups);
        assert_eq!(back.length_scale(), rig.length_scale());
    }

    #[test]
    fn damaged_cache_bytes_are_refused_not_trusted() {
        let rig = sketchface_rig_builtin::builtin_rig().unwrap();
        let bytes = encode(&rig);
        assert!(decode(&bytes[..bytes.len() - 1]).is_none());
        assert!(decode(&bytes[..bytes.len() / 2]).is_none());
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(decode(&longer).is_none());
        let mut other = bytes;
        other[7] ^= 1;
        assert!(decode(&other).is_none(), "another format version");
        // A length that claims more than the file holds allocates nothing.
        let mut huge = MAGIC.to_vec();
        huge.extend_from_slice(&u64::MAX.to_le_bytes());
        assert!(decode(&huge).is_none());
    }
}
