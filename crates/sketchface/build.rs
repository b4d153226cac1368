//! Names the build of the rig readers for the prepared-rig cache
//! (`src/rig_cache.rs`): a hash of every source file that decides how a
//! rig file is parsed (the core, the OBJ and glTF readers, the built-in rig,
//! this crate) and of Cargo.lock (the parsers' versions). Any edit to them,
//! committed or not, makes another build whose cache entries are its own.

use std::path::{Path, PathBuf};

/// FNV-1a, 64 bits.
fn fnv(h: &mut u64, bytes: &[u8]) {
    for &b in bytes {
        *h ^= b as u64;
        *h = h.wrapping_mul(0x100_0000_01b3);
    }
}

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else {
            out.push(p);
        }
    }
}

fn main() {
    let manifest = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").unwrap_or_default());
    let root = manifest.join("../..");
    let mut sources = vec![manifest.join("src"), manifest.join("build.rs")];
    for dir in ["crates/sketchface_core", "crates/sketchface_rig_builtin", "plugins/sketchface_io_obj", "plugins/sketchface_io_gltf"] {
        sources.push(root.join(dir).join("src"));
        sources.push(root.join(dir).join("Cargo.toml"));
    }
    sources.push(root.join("Cargo.lock"));
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    fnv(&mut h, std::env::var("CARGO_PKG_VERSION").unwrap_or_default().as_bytes());
    for s in &sources {
        if !s.exists() {
            continue;
        }
        println!("cargo:rerun-if-changed={}", s.display());
        let mut all = Vec::new();
        if s.is_dir() {
            files(s, &mut all);
        } else {
            all.push(s.clone());
        }
        all.sort();
        for f in all {
            let rel = f.strip_prefix(&root).unwrap_or(&f);
            fnv(&mut h, rel.to_string_lossy().as_bytes());
            fnv(&mut h, &std::fs::read(&f).unwrap_or_default());
            fnv(&mut h, &[0xff]);
        }
    }
    println!("cargo:rustc-env=SKETCHFACE_READER_SOURCES={h:016x}");
}
