//! The prepared-rig cache (`sketchface::rig_cache`): a folder of OBJ files
//! is read from the cache while it is unchanged, read afresh when a file
//! changes, and not cached at all when the cache is off. One test in its
//! own binary: it sets the process's environment.

use sketchface::core::RigReadOptions;
use sketchface::core::progress::NoProgress;

#[test]
fn an_obj_rig_is_read_from_the_cache_until_its_folder_changes() {
    let tmp = tempfile::tempdir().unwrap();
    let cache = tmp.path().join("cache");
    // SAFETY: this binary holds this one test, so nothing reads the
    // environment while it is set.
    unsafe { std::env::set_var("SKETCHFACE_CACHE_DIR", &cache) };
    unsafe { std::env::remove_var("SKETCHFACE_RIG_CACHE") };
    let registry = sketchface::App::default().registry().clone();
    let folder = tmp.path().join("head");
    let rig = sketchface::builtin_rig().unwrap();
    sketchface::save_rig(&registry, &rig, &folder, &NoProgress).unwrap();
    let opts = RigReadOptions::default();
    let load = || sketchface::load_rig(&registry, folder.to_str().unwrap(), &opts, &NoProgress).unwrap();

    // The first read parses the files and writes the cache.
    let first = load();
    let file = sketchface::rig_cache::path_for(&folder, &opts).unwrap();
    assert!(file.is_file(), "no cache file at {}", file.display());
    // The second is the cache's: mark the cached rig to see it come back.
    let mut marked = first.clone();
    marked.name = "from the cache".into();
    std::fs::write(&file, sketchface::rig_cache::encode(&marked)).unwrap();
    let second = load();
    assert_eq!(second.name, "from the cache");
    assert_eq!(second.neutral.positions, first.neutral.positions);
    assert_eq!(second.shapes, first.shapes);

    // A changed file (a comment appended: another size) is read afresh, and
    // cached under another key.
    let obj = std::fs::read_dir(&folder)
        .unwrap()
        .filter_map(|e| e.ok())
        .map(|e| e.path())
        .find(|p| p.extension().is_some_and(|x| x == "obj"))
        .unwrap();
    let mut text = std::fs::read_to_string(&obj).unwrap();
    text.push_str("# edited\n");
    std::fs::write(&obj, text).unwrap();
    let third = load();
    assert_eq!(third.name, first.name, "a stale cache was read");
    let again = sketchface::rig_cache::path_for(&folder, &opts).unwrap();
    assert_ne!(again, file);
    assert!(again.is_file());
    // Other read options are another key.
    let other = RigReadOptions { unit: Some(sketchface::core::LengthUnit::Millimetre), ..Default::default() };
    assert_ne!(sketchface::rig_cache::path_for(&folder, &other).unwrap(), again);

    // Off: neither read nor written.
    std::fs::write(&again, sketchface::rig_cache::encode(&marked)).unwrap();
    unsafe { std::env::set_var("SKETCHFACE_RIG_CACHE", "off") };
    assert!(!sketchface::rig_cache::enabled());
    assert_eq!(load().name, first.name, "the cache was read while off");
    unsafe { std::env::remove_var("SKETCHFACE_RIG_CACHE") };
    // A file another build of the readers wrote, even at this build's
    // place, is not read: it is read afresh (and overwritten).
    std::fs::write(&again, sketchface::rig_cache::encode_as(&marked, "format 1, readers 0123456789abcdef")).unwrap();
    assert_eq!(load().name, first.name, "another build's cache was read");
    assert_eq!(sketchface::rig_cache::decode(&std::fs::read(&again).unwrap()).map(|r| r.name), Some(first.name.clone()));
    // This build is named by the hash of its readers' sources, and two
    // builds never share a cache file.
    let build = sketchface::rig_cache::build_id();
    let hash = build.strip_prefix(&format!("format {}, readers ", sketchface::rig_cache::READER_FORMAT)).expect("the build id's form");
    assert!(hash.len() == 16 && hash.chars().all(|c| c.is_ascii_hexdigit()) && hash.chars().any(|c| c != '0'), "readers' hash `{hash}`");
    let opts = sketchface::core::RigReadOptions::default();
    let this = sketchface::rig_cache::path_for_build(&folder, &opts, &build).unwrap();
    assert_eq!(Some(this.clone()), sketchface::rig_cache::path_for(&folder, &opts));
    let other_build = sketchface::rig_cache::path_for_build(&folder, &opts, "format 2, readers 0123456789abcdef").unwrap();
    assert_ne!(this, other_build, "two builds of the readers share a cache file");
    // A damaged cache file is ignored.
    std::fs::write(&again, b"not a rig").unwrap();
    assert_eq!(load().name, first.name);

    // Only the most recently used rigs stay: many edits leave at most KEEP.
    for k in 0..sketchface::rig_cache::KEEP + 4 {
        let mut text = std::fs::read_to_string(&obj).unwrap();
        text.push_str(&format!("# edit {k}\n"));
        std::fs::write(&obj, text).unwrap();
        load();
    }
    let left = std::fs::read_dir(again.parent().unwrap())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.path().extension().is_some_and(|x| x == "rig"))
        .count();
    assert!(left <= sketchface::rig_cache::KEEP, "{left} cached rigs kept");
    assert!(sketchface::rig_cache::path_for(&folder, &opts).unwrap().is_file(), "the newest was pruned");
}
