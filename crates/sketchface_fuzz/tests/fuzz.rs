//! Every fuzz target for a fixed budget (CI): no panic, no hang, no
//! allocation over 1 GiB. `SKETCHFACE_FUZZ_EXECS` sets the budget (default
//! 3,000 a target); the example `fuzz` runs as long as asked.

#[global_allocator]
static ALLOC: sketchface_fuzz::TrackingAllocator = sketchface_fuzz::TrackingAllocator;

#[test]
fn every_target_survives_its_budget() {
    let execs: u64 = std::env::var("SKETCHFACE_FUZZ_EXECS").ok().and_then(|s| s.parse().ok()).unwrap_or(3_000);
    for target in sketchface_fuzz::targets::all() {
        assert!(!target.seeds.is_empty(), "{}: no seeds", target.name);
        let r = sketchface_fuzz::fuzz(&target, execs, 7);
        eprintln!("{}: {} executions in {:.1} s, slowest {:.1} ms", r.target, r.execs, r.seconds, r.slowest_ms);
        let first = r.panics.first().map(|(w, i)| format!("{w} on {:?}", String::from_utf8_lossy(&i[..i.len().min(300)])));
        assert!(
            r.clean(),
            "{}: {} panics (first: {first:?}), {} hangs, {} huge allocations",
            r.target,
            r.panics.len(),
            r.hangs.len(),
            r.huge.len()
        );
    }
}

#[test]
fn the_mutator_changes_inputs_and_repeats_from_its_seed() {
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
    let scratch = sketchface_fuzz::Scratch::new();
    for target in sketchface_fuzz::targets::all() {
        assert!(
            (target.run)(&target.seeds[0], &scratch),
            "{}: the first seed is refused, so the search starts far from valid input",
            target.name
        );
    }
}
