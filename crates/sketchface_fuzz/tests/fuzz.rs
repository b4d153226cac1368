//! Every fuzz target for a fixed budget (CI): no panic, no hang, no
//! allocation over 64 MB, and at least a floor of accepted inputs (a target
//! that refuses everything checks nothing past its parser).
//! `SKETCHFACE_FUZZ_EXECS` sets the budget (default 3,000 a target); the
//! example `fuzz` runs as long as asked.

#[global_allocator]
static ALLOC: sketchface_fuzz::TrackingAllocator = sketchface_fuzz::TrackingAllocator;

/// The tracker's largest allocation is one counter for the process: the
/// tests that fuzz take turns, so none reads another's allocations (or
/// resets them under it).
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The fewest accepted inputs per 1,000 executions, per target: about half
/// of what each accepts at the default budget and seed (measured; see
/// BENCHMARKS.md "Fuzzing").
fn floor_per_thousand(target: &str) -> u64 {
    match target {
        "geometry" => 450,
        "gltf" => 200,
        "svg" => 150,
        "obj" => 100,
        "job-svg" => 80,
        "rig-json" | "job-script" => 40,
        "stroke-json" | "job-json" => 20,
        _ => 15,
    }
}

#[test]
fn every_target_survives_its_budget() {
    let _turn = one_at_a_time();
    let execs: u64 = std::env::var("SKETCHFACE_FUZZ_EXECS").ok().and_then(|s| s.parse().ok()).unwrap_or(3_000);
    for target in sketchface_fuzz::targets::all() {
        assert!(!target.seeds.is_empty(), "{}: no seeds", target.name);
        let r = sketchface_fuzz::fuzz(&target, execs, 7);
        eprintln!("{}: {} executions ({} accepted) in {:.1} s, slowest {:.1} ms", r.target, r.execs, r.accepted, r.seconds, r.slowest_ms);
        let first = r.panics.first().map(|(w, i)| format!("{w} on {:?}", String::from_utf8_lossy(&i[..i.len().min(300)])));
        assert!(
            r.clean(),
            "{}: {} panics (first: {first:?}), {} hangs (saved: {:?}), {} huge allocations",
            r.target,
            r.panics.len(),
            r.hangs.len(),
            r.hang_files,
            r.huge.len()
        );
        let floor = floor_per_thousand(r.target) * execs / 1000;
        assert!(r.accepted >= floor, "{}: only {} of {} inputs accepted (floor {floor})", r.target, r.accepted, r.execs);
    }
}

/// The watchdog sees a hang while it happens: the hanging execution itself
/// finds its input saved before it returns.
#[test]
fn the_watchdog_reports_a_hang_while_it_runs_with_its_input() {
    let _turn = one_at_a_time();
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().to_owned();
    let target = sketchface_fuzz::Target {
        name: "sleepy",
        seeds: vec![b"quick".to_vec(), b"HANG here".to_vec()],
        dictionary: Vec::new(),
        run: Box::new(move |bytes, _| {
            if !bytes.starts_with(b"HANG") {
                return true;
            }
            // Wait (up to 20 s) for the watchdog to save this very input.
            let end = std::time::Instant::now() + std::time::Duration::from_secs(20);
            while std::time::Instant::now() < end {
                let saved =
                    std::fs::read_dir(&dir).into_iter().flatten().flatten().any(|e| std::fs::read(e.path()).is_ok_and(|b| b == bytes));
                if saved {
                    return true;
                }
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
            false
        }),
    };
    let options = sketchface_fuzz::Options { hang_ms: 100.0, abort_ms: 60_000.0, out_dir: out.path().to_owned(), progress_every: 0 };
    let r = sketchface_fuzz::fuzz_with(&target, 2, 1, &options);
    assert_eq!(r.accepted, 2, "the hanging execution never saw its input saved");
    assert_eq!(r.hangs.len(), 1);
    assert_eq!(r.hang_files.len(), 1);
    assert_eq!(std::fs::read(&r.hang_files[0]).unwrap(), b"HANG here");
    assert!(r.hang_files[0].file_name().unwrap().to_string_lossy().starts_with("hang-sleepy-1"));
}

#[test]
fn the_mutator_changes_inputs_and_repeats_from_its_seed() {
    let _turn = one_at_a_time();
    let seeds = vec![b"v 1 2 3\n".to_vec()];
    let run = |seed| {
        let mut rng = sketchface_fuzz::Rng::new(seed);
        (0..50).map(|_| sketchface_fuzz::mutate(&mut rng, &seeds[0], &seeds, &[b"f "])).collect::<Vec<_>>()
    };
    let a = run(3);
    assert_eq!(a, run(3));
    assert!(a.iter().filter(|m| **m != seeds[0]).count() > 40);
}

#[test]
fn every_targets_first_seed_is_accepted() {
    let _turn = one_at_a_time();
    let scratch = sketchface_fuzz::Scratch::new();
    for target in sketchface_fuzz::targets::all() {
        assert!(
            (target.run)(&target.seeds[0], &scratch),
            "{}: the first seed is refused, so the search starts far from valid input",
            target.name
        );
    }
}

/// Issue 37: the built-in job's strokes with one point 6.4e12 px off the
/// picture (`shared/data/fuzz/far-point-hangs-report.svg`) once ran past
/// two minutes, drawing report.png. It is now a seed of `job-svg`, which
/// goes on through the outputs, and it is refused as it is read, naming
/// the point.
#[test]
fn the_far_point_that_hung_the_report_is_a_seed_and_is_refused() {
    let _turn = one_at_a_time();
    let far = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/fuzz/far-point-hangs-report.svg");
    let Ok(bytes) = std::fs::read(&far) else {
        assert!(std::env::var("CI").map_or(true, |v| v != "true"), "{} is missing in CI", far.display());
        eprintln!("SKIPPED (not in CI): {} is missing", far.display());
        return;
    };
    let target = sketchface_fuzz::targets::all().into_iter().find(|t| t.name == "job-svg").unwrap();
    assert!(target.seeds.contains(&bytes), "the far point is not among job-svg's seeds");
    let scratch = sketchface_fuzz::Scratch::new();
    assert!(!(target.run)(&bytes, &scratch), "a stroke point 6.4e12 px off the picture was accepted");
    // The message names the point.
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(&far, dir.path().join("strokes.svg")).unwrap();
    let job = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../examples/builtin-surprise/job.rhai");
    std::fs::copy(&job, dir.path().join("job.rhai")).unwrap();
    let mut loaded =
        sketchface_script::load_job(&dir.path().join("job.rhai"), std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false))).unwrap();
    let registry = sketchface::App::default().registry().clone();
    let mut rigs = |p: &str, _: Option<&str>| {
        sketchface::load_rig(&registry, p, &Default::default(), &sketchface_core::progress::NoProgress).map(std::sync::Arc::new)
    };
    let Err(e) = sketchface_script::build_job(&mut loaded, &registry, &mut rigs) else { panic!("the far point was accepted") };
    let e = e.to_string();
    assert!(e.contains("strokes.svg") && e.contains("px outside the 1024 x 1024 picture") && e.contains("point 39"), "{e}");
}
