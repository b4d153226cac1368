//! Fuzz for as long as asked:
//! `cargo run --release -p sketchface_fuzz --example fuzz -- [EXECS] [TARGET...]`
//! (default 1,000,000 executions of every target). Prints each target's
//! figures; exits non-zero on any panic, hang or allocation over 64 MB,
//! printing the input that caused it.

#[global_allocator]
static ALLOC: sketchface_fuzz::TrackingAllocator = sketchface_fuzz::TrackingAllocator;

fn main() -> std::process::ExitCode {
    sketchface::core::panic_report::install();
    let mut args = std::env::args().skip(1);
    let execs: u64 = args.next().and_then(|a| a.parse().ok()).unwrap_or(1_000_000);
    let names: Vec<String> = args.collect();
    let seed: u64 = std::env::var("SKETCHFACE_FUZZ_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut clean = true;
    for target in sketchface_fuzz::targets::all() {
        if !names.is_empty() && !names.iter().any(|n| n == target.name) {
            continue;
        }
        // A line every 100,000 executions: a long run stopped early still says what it did.
        let options = sketchface_fuzz::Options { progress_every: 100_000, ..Default::default() };
        let r = sketchface_fuzz::fuzz_with(&target, execs, seed, &options);
        println!(
            "{}: {} executions ({} accepted) in {:.1} s ({:.0} a second), {} panics, {} hangs (> {} ms; slowest {:.1} ms), largest allocation {:.1} MB",
            r.target,
            r.execs,
            r.accepted,
            r.seconds,
            r.execs as f64 / r.seconds.max(1e-9),
            r.panics.len(),
            r.hangs.len(),
            sketchface_fuzz::HANG_MS,
            r.slowest_ms,
            r.largest_allocation as f64 / 1e6
        );
        for (bytes, input) in r.huge.iter().take(2) {
            println!(
                "  allocation of {:.1} MB on ({} bytes): {:?}",
                *bytes as f64 / 1e6,
                input.len(),
                String::from_utf8_lossy(&input[..input.len().min(600)])
            );
        }
        for (what, input) in r.panics.iter().take(3) {
            println!("  panic: {what}\n  input ({} bytes): {:?}", input.len(), String::from_utf8_lossy(&input[..input.len().min(400)]));
        }
        clean &= r.clean();
    }
    if clean { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::FAILURE }
}
