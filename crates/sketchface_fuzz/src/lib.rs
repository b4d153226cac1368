//! Fuzzing on stable Rust: a seeded mutation loop over every reader (OBJ,
//! glTF/glb, SVG, stroke JSON, rig.json), the Rhai job scripts and the job
//! builder, and structured geometry (random meshes, degenerate and
//! non-manifold, with random chains and strokes) built with `arbitrary`.
//!
//! Each execution runs under `catch_unwind`: a panic is a finding, kept
//! with its input. A watchdog thread reports an execution slower than
//! [`HANG_MS`] while it runs and saves its input, and stops the process if
//! one never returns ([`Options`]); the largest single allocation is
//! tracked by [`TrackingAllocator`] (install it as the `#[global_allocator]`
//! of the binary that fuzzes) against [`MAX_ALLOCATION`].
//!
//! `tests/fuzz.rs` runs every target for a fixed budget in CI;
//! `cargo run --release -p sketchface_fuzz --example fuzz -- [EXECS] [TARGET...]`
//! runs as long as asked.

use std::alloc::{GlobalAlloc, Layout, System};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

pub mod jobs;
pub mod targets;

/// An execution slower than this is a hang.
pub const HANG_MS: f64 = 2000.0;

/// The largest single allocation an input may cause (64 MB: a reader that
/// trusts a count in the file is caught long before memory runs out).
pub const MAX_ALLOCATION: usize = 64 << 20;

static LARGEST: AtomicUsize = AtomicUsize::new(0);

/// The system allocator, recording the largest single request.
pub struct TrackingAllocator;

// SAFETY: every call is forwarded unchanged to the system allocator.
unsafe impl GlobalAlloc for TrackingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(ptr, layout) }
    }

    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        LARGEST.fetch_max(layout.size(), Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.alloc_zeroed(layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        LARGEST.fetch_max(new_size, Ordering::Relaxed);
        // SAFETY: as above.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// The largest allocation since the last call (0 without the tracker).
pub fn take_largest_allocation() -> usize {
    LARGEST.swap(0, Ordering::Relaxed)
}

/// A fuzz target: seeds to start from, and what one input exercises. The
/// function's `Result` is the code's own verdict (an error is a handled
/// input, not a finding); only panics, hangs and huge allocations are.
pub struct Target {
    pub name: &'static str,
    pub seeds: Vec<Vec<u8>>,
    /// Tokens the mutator splices in (keywords of the format).
    pub dictionary: Vec<&'static [u8]>,
    /// Whether the code accepted the input (read it, built the job).
    pub run: Box<dyn Fn(&[u8], &Scratch) -> bool>,
}

/// A folder for the files an execution writes (on tmpfs where there is one).
pub struct Scratch {
    dir: tempfile::TempDir,
}

impl Scratch {
    /// # Panics
    /// When no temporary folder can be made.
    pub fn new() -> Self {
        let shm = Path::new("/dev/shm");
        let dir = if shm.is_dir() { tempfile::tempdir_in(shm) } else { tempfile::tempdir() };
        Self { dir: dir.expect("a temporary folder for the fuzzer") }
    }

    /// `name` in the folder, written with `bytes`.
    ///
    /// # Panics
    /// When the file cannot be written (the machine, not the input).
    pub fn file(&self, name: &str, bytes: &[u8]) -> PathBuf {
        let p = self.dir.path().join(name);
        std::fs::write(&p, bytes).expect("writing a fuzz input");
        p
    }

    pub fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Default for Scratch {
    fn default() -> Self {
        Self::new()
    }
}

/// A small fast generator (xorshift64*), seeded: runs repeat exactly.
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed.max(1))
    }

    #[allow(clippy::should_implement_trait)]
    pub fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// In `0..n` (`n` > 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Interesting byte strings for numbers and structure in text formats.
const TEXT_TOKENS: [&[u8]; 16] = [
    b"0",
    b"-1",
    b"1e308",
    b"-1e308",
    b"NaN",
    b"inf",
    b"4294967295",
    b"18446744073709551616",
    b"\n",
    b" ",
    b"\"",
    b"[",
    b"]",
    b"{",
    b"}",
    b",",
];

/// One mutation of `input`: bit flips, byte changes, deletions,
/// duplications, insertions of tokens, splices with another seed.
pub fn mutate(rng: &mut Rng, input: &[u8], seeds: &[Vec<u8>], dictionary: &[&[u8]]) -> Vec<u8> {
    let mut out = input.to_vec();
    let rounds = 1 + rng.below(4);
    for _ in 0..rounds {
        let len = out.len();
        match rng.below(9) {
            0 if len > 0 => {
                let i = rng.below(len);
                out[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                out[i] = rng.next() as u8;
            }
            2 if len > 0 => {
                let (a, n) = (rng.below(len), 1 + rng.below(16.min(len)));
                out.drain(a..(a + n).min(len));
            }
            3 if len > 0 => {
                let (a, n) = (rng.below(len), 1 + rng.below(64.min(len)));
                let piece: Vec<u8> = out[a..(a + n).min(len)].to_vec();
                let at = rng.below(len + 1);
                out.splice(at..at, piece);
            }
            4 | 5 => {
                let token: &[u8] = if !dictionary.is_empty() && rng.below(2) == 0 {
                    dictionary[rng.below(dictionary.len())]
                } else {
                    TEXT_TOKENS[rng.below(16)]
                };
                let at = rng.below(len + 1);
                out.splice(at..at, token.iter().copied());
            }
            6 if len > 0 => {
                // Replace a run of digits with an interesting number.
                let i = rng.below(len);
                if out[i].is_ascii_digit() {
                    let mut j = i;
                    while j < len && (out[j].is_ascii_digit() || out[j] == b'.') {
                        j += 1;
                    }
                    let token = TEXT_TOKENS[rng.below(8)];
                    out.splice(i..j, token.iter().copied());
                }
            }
            7 if !seeds.is_empty() => {
                let other = &seeds[rng.below(seeds.len())];
                if !other.is_empty() && len > 0 {
                    let (a, b) = (rng.below(len), rng.below(other.len()));
                    out.truncate(a);
                    out.extend_from_slice(&other[b..]);
                }
            }
            _ if len > 0 => {
                out.truncate(rng.below(len));
            }
            _ => out.push(rng.next() as u8),
        }
    }
    out
}

/// What a run found.
#[derive(Debug, Default)]
pub struct Report {
    pub target: &'static str,
    pub execs: u64,
    /// Panics: the message and the input that caused it.
    pub panics: Vec<(String, Vec<u8>)>,
    /// Executions slower than [`Options::hang_ms`].
    pub hangs: Vec<(f64, Vec<u8>)>,
    pub slowest_ms: f64,
    /// The largest single allocation (0 without [`TrackingAllocator`]).
    pub largest_allocation: usize,
    /// Inputs that allocated over [`MAX_ALLOCATION`] at once.
    pub huge: Vec<(usize, Vec<u8>)>,
    pub seconds: f64,
    /// Inputs the code accepted (the rest it refused with an error).
    pub accepted: u64,
    /// Where the watchdog saved the inputs of executions that hung.
    pub hang_files: Vec<PathBuf>,
}

impl Report {
    /// No panic, no hang, no allocation over [`MAX_ALLOCATION`].
    pub fn clean(&self) -> bool {
        self.panics.is_empty() && self.hangs.is_empty() && self.huge.is_empty()
    }
}

/// How a run watches its executions.
#[derive(Clone, Debug)]
pub struct Options {
    /// An execution running longer is a hang: reported while it runs, its
    /// input saved.
    pub hang_ms: f64,
    /// An execution running longer than this never returns: the process
    /// stops (a real endless loop fails CI instead of stalling it).
    pub abort_ms: f64,
    /// Where hanging inputs are saved (`hang-<target>-<execution>.bin`).
    pub out_dir: PathBuf,
    /// Every this many executions, a line of figures so far on stderr
    /// (0: none), so a long run that is stopped still says what it did.
    pub progress_every: u64,
}

impl Default for Options {
    /// [`HANG_MS`], 60 s, and `SKETCHFACE_FUZZ_OUT` or
    /// `<temp>/sketchface-fuzz`.
    fn default() -> Self {
        let out_dir = std::env::var_os("SKETCHFACE_FUZZ_OUT").map_or_else(|| std::env::temp_dir().join("sketchface-fuzz"), PathBuf::from);
        Self { hang_ms: HANG_MS, abort_ms: 60_000.0, out_dir, progress_every: 0 }
    }
}

/// The execution the watchdog looks at.
struct Running {
    k: u64,
    start: Instant,
    input: Vec<u8>,
    busy: bool,
    reported: bool,
}

/// Writes straight to the process's stderr (not the test harness's
/// captured output): a hang is seen as it happens.
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr().lock(), "{line}");
}

/// Watches the running execution: past `hang_ms` it saves the input and
/// says so, once; past `abort_ms` it stops the process.
fn watchdog(
    name: &'static str,
    options: Options,
    running: std::sync::Arc<std::sync::Mutex<Running>>,
    saved: std::sync::Arc<std::sync::Mutex<Vec<PathBuf>>>,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) {
    let tick = std::time::Duration::from_secs_f64((options.hang_ms / 10.0).clamp(5.0, 100.0) / 1e3);
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(tick);
        let Ok(mut r) = running.lock() else { return };
        if !r.busy {
            continue;
        }
        let ms = r.start.elapsed().as_secs_f64() * 1e3;
        if ms > options.hang_ms && !r.reported {
            r.reported = true;
            let file = options.out_dir.join(format!("hang-{name}-{}.bin", r.k));
            let kept = std::fs::create_dir_all(&options.out_dir).and_then(|()| std::fs::write(&file, &r.input));
            match kept {
                Ok(()) => {
                    say(&format!("fuzz: {name}: execution {} has run {ms:.0} ms (a hang); its input is saved at {}", r.k, file.display()))
                }
                Err(e) => say(&format!(
                    "fuzz: {name}: execution {} has run {ms:.0} ms (a hang); its input could not be saved at {}: {e}",
                    r.k,
                    file.display()
                )),
            }
            if let Ok(mut s) = saved.lock() {
                s.push(file);
            }
        }
        if ms > options.abort_ms {
            say(&format!(
                "fuzz: {name}: execution {} has not returned after {:.0} s: stopping (its input is in {})",
                r.k,
                ms / 1e3,
                options.out_dir.display()
            ));
            std::process::exit(101);
        }
    }
}

/// Runs `target` for `execs` executions from `seed` with the default
/// [`Options`].
pub fn fuzz(target: &Target, execs: u64, seed: u64) -> Report {
    fuzz_with(target, execs, seed, &Options::default())
}

/// Runs `target` for `execs` executions from `seed`: each input a mutation
/// of a seed or of an earlier input (a small pool of recent inputs the code
/// accepted or rejected quickly keeps the search near valid files). A
/// watchdog thread reports a hang while it happens ([`Options`]).
pub fn fuzz_with(target: &Target, execs: u64, seed: u64, options: &Options) -> Report {
    use std::sync::{Arc, Mutex, atomic::AtomicBool};
    let running = Arc::new(Mutex::new(Running { k: 0, start: Instant::now(), input: Vec::new(), busy: false, reported: false }));
    let saved: Arc<Mutex<Vec<PathBuf>>> = Arc::default();
    let stop = Arc::new(AtomicBool::new(false));
    let dog = {
        let (name, options, running, saved, stop) =
            (target.name, options.clone(), Arc::clone(&running), Arc::clone(&saved), Arc::clone(&stop));
        std::thread::Builder::new().name("fuzz-watchdog".into()).spawn(move || watchdog(name, options, running, saved, stop)).ok()
    };
    let mut report = fuzz_watched(target, execs, seed, &running, options);
    stop.store(true, Ordering::Relaxed);
    if let Some(d) = dog {
        let _ = d.join();
    }
    report.hang_files = saved.lock().map(|s| s.clone()).unwrap_or_default();
    report
}

fn fuzz_watched(target: &Target, execs: u64, seed: u64, running: &std::sync::Mutex<Running>, options: &Options) -> Report {
    let hang_ms = options.hang_ms;
    let scratch = Scratch::new();
    let mut rng = Rng::new(seed ^ (target.name.len() as u64).wrapping_mul(0x9E37_79B9));
    let mut pool: Vec<Vec<u8>> = target.seeds.clone();
    // Inputs the code accepted: three mutations in four start from one, so
    // the search stays near valid files however many it refuses.
    let mut accepted_pool: Vec<Vec<u8>> = Vec::new();
    let mut report = Report { target: target.name, ..Report::default() };
    let t0 = Instant::now();
    take_largest_allocation();
    for k in 0..execs {
        // The seeds themselves first, then mutations.
        let input = if (k as usize) < target.seeds.len() {
            target.seeds[k as usize].clone()
        } else {
            let base = if !accepted_pool.is_empty() && rng.below(4) != 0 {
                &accepted_pool[rng.below(accepted_pool.len())]
            } else {
                &pool[rng.below(pool.len())]
            };
            mutate(&mut rng, base, &target.seeds, &target.dictionary)
        };
        if let Ok(mut r) = running.lock() {
            *r = Running { k, start: Instant::now(), input: input.clone(), busy: true, reported: false };
        }
        let t = Instant::now();
        let outcome = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| (target.run)(&input, &scratch)));
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if let Ok(mut r) = running.lock() {
            r.busy = false;
        }
        report.execs += 1;
        if options.progress_every > 0 && report.execs.is_multiple_of(options.progress_every) {
            say(&format!(
                "fuzz: {}: {} executions ({} accepted) in {:.0} s, {} panics, {} hangs, slowest {:.1} ms",
                target.name,
                report.execs,
                report.accepted,
                t0.elapsed().as_secs_f64(),
                report.panics.len(),
                report.hangs.len(),
                report.slowest_ms
            ));
        }
        report.slowest_ms = report.slowest_ms.max(ms);
        let largest = take_largest_allocation();
        // The seeds' runs warm the process up: faer's matrix kernels keep a
        // 64 MiB scratch page per thread, made at its first factorisation,
        // whatever the input. Mutations are measured from then on.
        let seeding = (k as usize) < target.seeds.len();
        if !seeding {
            report.largest_allocation = report.largest_allocation.max(largest);
        }
        if largest > MAX_ALLOCATION && !seeding {
            report.huge.push((largest, input.clone()));
        }
        if ms > hang_ms {
            report.hangs.push((ms, input.clone()));
        }
        match outcome {
            Err(panic) => {
                let what = sketchface_core::panic_report::describe(&*panic);
                if report.panics.len() < 20 {
                    report.panics.push((what, input));
                }
            }
            Ok(accepted) => {
                // Accepted inputs always join the pool, refused ones one
                // time in eight: the search stays near valid files.
                report.accepted += u64::from(accepted);
                if accepted {
                    if accepted_pool.len() < 256 {
                        accepted_pool.push(input.clone());
                    } else {
                        let i = rng.below(accepted_pool.len());
                        accepted_pool[i] = input.clone();
                    }
                }
                if !accepted && rng.below(8) != 0 {
                    continue;
                }
                if pool.len() < 256 {
                    pool.push(input);
                } else {
                    let i = rng.below(pool.len());
                    pool[i] = input;
                }
            }
        }
    }
    report.seconds = t0.elapsed().as_secs_f64();
    report
}
