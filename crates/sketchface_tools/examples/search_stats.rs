//! What the fast search's exact fits cost, lever by lever (issue 23 item 1).
//!
//! `cargo run --release -p sketchface_tools --example search_stats -- [--edits N] [--seeds N] [--levers I,J,..] [--edit K] [JOB.rhai ...]`
//! (default: examples/ict-surprised/job.rhai, 20 edits). Each job runs with
//! `strategy: "correspond.fast"` in one session per lever set; the sessions
//! take turns on the same edits (the first region's stroke, or region K's,
//! moved half a pixel up or down), so machine noise falls on all of them alike. Printed
//! per lever set and region over the warm edits: candidates scored by F1's
//! affine form, exact bounded fits, fits a neighbour's bound made
//! unnecessary, active-set steps, and the median correspondence time; and
//! whether every search chose what the first lever set chose. `--levers`
//! runs only the lever sets of those indices (0 the code before).
//! `--speculation` compares instead two sessions with the default levers:
//! the regions strictly in turn, and the pipeline's speculative passes
//! (regions after a known answer searched at once on the rayon pool);
//! the results must be equal, bit for bit.
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Mutex};

use sketchface::core::progress::NoProgress;
use sketchface::core::{Correspondence, CorrespondenceProblem, CorrespondenceStrategy, RigReadOptions};
use sketchface::correspond::{FastOptions, FastSearch, Layout, Settings, fast_search_with, search_params, to_sample_units};

/// `correspond.fast` with chosen levers, recording each search.
struct Recorder {
    options: FastOptions,
    log: Mutex<Vec<(String, FastSearch)>>,
    /// Per search: region, from scratch (else again), milliseconds.
    times: Mutex<Vec<(String, bool, f64)>>,
}

impl CorrespondenceStrategy for Recorder {
    fn id(&self) -> &'static str {
        "correspond.fast"
    }
    fn description(&self) -> &'static str {
        "correspond.fast, recorded"
    }
    fn params(&self) -> &'static [sketchface::core::ParamSpec] {
        sketchface_correspond_fast_params()
    }
    fn correspond(&self, problem: &CorrespondenceProblem<'_>) -> sketchface::core::Result<Correspondence> {
        self.search(problem, None)
    }
    fn correspond_again(&self, problem: &CorrespondenceProblem<'_>, previous: &Correspondence) -> sketchface::core::Result<Correspondence> {
        self.search(problem, Some(previous))
    }
}

impl Recorder {
    /// As `correspond.fast` does: from scratch, or again from `previous`.
    fn search(&self, problem: &CorrespondenceProblem<'_>, previous: Option<&Correspondence>) -> sketchface::core::Result<Correspondence> {
        let settings = Settings::from_problem(self.id(), problem, self.params())?;
        let layout = Layout::new(problem, settings.spacing)?;
        let (stride, seeds) = search_params(self.id(), problem, &layout)?;
        let starts = previous.map(|p| layout.anchors_near(&p.stroke_positions)).unwrap_or_default();
        let t = std::time::Instant::now();
        let s = fast_search_with(problem, &layout, &settings, stride, seeds, self.options, &starts)?;
        let ms = t.elapsed().as_secs_f64() * 1e3;
        if let Ok(mut times) = self.times.lock() {
            times.push((problem.region.to_owned(), previous.is_none(), ms));
        }
        self.log
            .lock()
            .map_err(|_| sketchface::core::Error::invalid("search_stats", "poisoned", "rerun"))?
            .push((problem.region.to_owned(), s));
        let (targets, u) = layout.place(s.candidate);
        Ok(Correspondence {
            targets,
            stroke_positions: to_sample_units(&layout, &u),
            energy: s.energy,
            candidates: s.evaluated + s.exact_fits,
        })
    }
}

fn sketchface_correspond_fast_params() -> &'static [sketchface::core::ParamSpec] {
    &[sketchface::correspond::BETA, sketchface::correspond::SPACING, sketchface::correspond::STRIDE, sketchface::correspond::SEEDS]
}

const BEFORE: FastOptions = FastOptions {
    neighbour_bounds: true,
    warm_from_nearest: true,
    gap_bounds: false,
    dual_iterations: 0,
    accelerated: false,
    span_bound: true,
    best_first: false,
};
/// The region's box fit, one candidate at a time in the order of the affine score.
const IN_ORDER: FastOptions = FastOptions { dual_iterations: 8, accelerated: true, ..BEFORE };
const LEVERS: [(&str, FastOptions); 10] = [
    ("neighbour bounds, warm from the nearest fit (before)", BEFORE),
    ("+ gap bounds", FastOptions { gap_bounds: true, ..BEFORE }),
    ("+ the region's box fit, 4 plain steps", FastOptions { dual_iterations: 4, accelerated: false, ..IN_ORDER }),
    ("+ the region's box fit, 8 accelerated steps (default)", IN_ORDER),
    ("+ the region's box fit, 16 accelerated steps", FastOptions { dual_iterations: 16, ..IN_ORDER }),
    ("+ the region's box fit, 8 accelerated steps, + gap bounds", FastOptions { gap_bounds: true, ..IN_ORDER }),
    ("+ the region's box fit, 8 accelerated steps, no span bound", FastOptions { span_bound: false, ..IN_ORDER }),
    ("best first, 8 accelerated steps", FastOptions { best_first: true, ..IN_ORDER }),
    ("best first, 16 accelerated steps", FastOptions { best_first: true, dual_iterations: 16, ..IN_ORDER }),
    ("best first, 32 accelerated steps", FastOptions { best_first: true, dual_iterations: 32, ..IN_ORDER }),
];

fn main() {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut edits = 20usize;
    if let Some(i) = args.iter().position(|a| a == "--edits") {
        edits = args.get(i + 1).and_then(|s| s.parse().ok()).unwrap_or(edits);
        args.drain(i..(i + 2).min(args.len()));
    }
    let mut seeds = None;
    if let Some(i) = args.iter().position(|a| a == "--seeds") {
        seeds = args.get(i + 1).and_then(|s| s.parse::<f64>().ok());
        args.drain(i..(i + 2).min(args.len()));
    }
    let mut edited = 0usize;
    if let Some(i) = args.iter().position(|a| a == "--edit") {
        edited = args.get(i + 1).and_then(|s| s.parse().ok()).unwrap_or(edited);
        args.drain(i..(i + 2).min(args.len()));
    }
    let mut only: Option<Vec<usize>> = None;
    if let Some(i) = args.iter().position(|a| a == "--levers") {
        only = args.get(i + 1).map(|s| s.split(',').filter_map(|x| x.parse().ok()).collect());
        args.drain(i..(i + 2).min(args.len()));
    }
    let speculation = args.iter().any(|a| a == "--speculation");
    args.retain(|a| a != "--speculation");
    // (name, levers, whether the passes speculate)
    let levers: Vec<(&str, FastOptions, bool)> = if speculation {
        vec![("default levers, regions strictly in turn", IN_ORDER, false), ("default levers, speculative passes", IN_ORDER, true)]
    } else {
        LEVERS.iter().enumerate().filter(|(i, _)| only.as_ref().is_none_or(|o| o.contains(i))).map(|(_, (n, o))| (*n, *o, true)).collect()
    };
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let jobs: Vec<PathBuf> =
        if args.is_empty() { vec![root.join("examples/ict-surprised/job.rhai")] } else { args.iter().map(PathBuf::from).collect() };
    for path in jobs {
        let base = sketchface::App::default().registry().clone();
        let mut loaded = match sketchface_script::load_job(&path, Arc::new(AtomicBool::new(false))) {
            Ok(l) => l,
            Err(e) => {
                eprintln!("{}: {e}", path.display());
                continue;
            }
        };
        let mut rigs = |p: &str, n: Option<&str>| {
            let opts = RigReadOptions { neutral: n.map(str::to_owned), ..Default::default() };
            sketchface::load_rig(&base, p, &opts, &NoProgress).map(Arc::new)
        };
        let mut job = match sketchface_script::build_job(&mut loaded, &base, &mut rigs) {
            Ok(j) => j,
            Err(e) => {
                eprintln!("{}: {e}", path.display());
                continue;
            }
        };
        job.strategy = "correspond.fast".into();
        if let Some(n) = seeds {
            job.strategy_params = job.strategy_params.clone().with("seeds", sketchface::core::ParamValue::Number(n));
        }
        let mut sessions: Vec<(Arc<Recorder>, sketchface_pipeline::Session)> = levers
            .iter()
            .map(|(_, options, speculative)| {
                let rec = Arc::new(Recorder { options: *options, log: Mutex::new(Vec::new()), times: Mutex::new(Vec::new()) });
                let mut registry = sketchface::App::default().registry().clone();
                registry.register_correspondence(rec.clone());
                let mut session = sketchface_pipeline::Session::new(registry);
                session.set_speculative(*speculative);
                (rec, session)
            })
            .collect();
        // Cold runs (not counted).
        for (rec, s) in &mut sessions {
            if let Err(e) = s.run(&job, &NoProgress) {
                eprintln!("{}: {e}", path.display());
                return;
            }
            rec.log.lock().map(|mut l| l.clear()).ok();
            rec.times.lock().map(|mut l| l.clear()).ok();
        }
        let mut times: Vec<Vec<f64>> = vec![Vec::new(); sessions.len()];
        let mut results_equal = true;
        for k in 0..edits {
            let Some(region) = job.regions.get_mut(edited) else {
                eprintln!("{}: no region {edited}", path.display());
                return;
            };
            for p in &mut region.stroke.points {
                p.y += if k % 2 == 0 { 0.5 } else { -0.5 };
            }
            let mut first: Option<Vec<f64>> = None;
            for (i, (_, s)) in sessions.iter_mut().enumerate() {
                match s.run(&job, &NoProgress) {
                    Ok(r) => {
                        times[i].push(r.timings.correspond_ms);
                        match &first {
                            Some(w) => results_equal &= *w == r.weights,
                            None => first = Some(r.weights),
                        }
                    }
                    Err(e) => {
                        eprintln!("{}: {e}", path.display());
                        return;
                    }
                }
            }
        }
        println!("{} ({} warm edits, region {edited} edited)", path.display(), edits);
        println!("  every session's weights equal after every edit: {results_equal}");
        let logs: Vec<Vec<(String, FastSearch)>> =
            sessions.iter().map(|(r, _)| r.log.lock().map(|l| l.clone()).unwrap_or_default()).collect();
        for (i, (name, _, _)) in levers.iter().enumerate() {
            let same = logs[i].len() == logs[0].len()
                && logs[i]
                    .iter()
                    .zip(&logs[0])
                    .all(|(a, b)| a.1.candidate == b.1.candidate && (a.1.energy - b.1.energy).abs() <= 1e-9 * b.1.energy.abs().max(1e-12));
            times[i].sort_by(f64::total_cmp);
            let median = times[i].get(times[i].len() / 2).copied().unwrap_or(f64::NAN);
            let fastest = times[i].first().copied().unwrap_or(f64::NAN);
            println!("  {name}: correspond median {median:.1} ms a run, fastest {fastest:.1}; same choices as the first: {same}");
            if speculation {
                // The regions' searches one by one: what a machine with a
                // core per region would take, every guess right (the
                // first region alone, then the others' first searches at
                // once, then every second search at once).
                let times = sessions[i].0.times.lock().map(|t| t.clone()).unwrap_or_default();
                let median = |region: &str, scratch: bool| {
                    let mut v: Vec<f64> = times.iter().filter(|(r, s, _)| r == region && *s == scratch).map(|x| x.2).collect();
                    v.sort_by(f64::total_cmp);
                    v.get(v.len() / 2).copied().unwrap_or(0.0)
                };
                let names: Vec<String> = job.regions.iter().map(|r| r.name.clone()).collect();
                let mut line = String::new();
                for n in &names {
                    line += &format!(" {n} {:.2}/{:.2}", median(n, true), median(n, false));
                }
                println!("    median search ms, from scratch/again:{line}");
                let edited_first = median(&names[edited], true);
                let rest_first = names.iter().enumerate().filter(|(k, _)| *k > edited).map(|(_, n)| median(n, true)).fold(0.0, f64::max);
                let again = names.iter().map(|n| median(n, false)).fold(0.0, f64::max);
                let serial: f64 = names.iter().enumerate().filter(|(k, _)| *k >= edited).map(|(_, n)| median(n, true)).sum::<f64>()
                    + names.iter().map(|n| median(n, false)).sum::<f64>();
                println!(
                    "    in turn {serial:.1} ms of searches; a core per region, every guess right: {:.1} ms ({edited_first:.1} + {rest_first:.1} + {again:.1})",
                    edited_first + rest_first + again
                );
            }
            let sp = sessions[i].1.speculation();
            if sp != Default::default() {
                println!("    speculative searches: {} taken, {} guessed wrong (searched again)", sp.taken, sp.wasted);
            }
            let mut regions: Vec<String> = Vec::new();
            for (r, _) in &logs[i] {
                if !regions.contains(r) {
                    regions.push(r.clone());
                }
            }
            for r in regions {
                let of: Vec<&FastSearch> = logs[i].iter().filter(|(n, _)| *n == r).map(|(_, s)| s).collect();
                let per = |f: &dyn Fn(&FastSearch) -> usize| of.iter().map(|s| f(s)).sum::<usize>() as f64 / edits as f64;
                println!(
                    "    {r:<8} a run: {:>4.0} scored, {:>4.0} exact fits, {:>4.0} pruned by a neighbour, {:>4.0} by a gap bound, {:>4.0} by the region's box fit, {:>5.0} active-set steps ({:.1} searches)",
                    per(&|s| s.evaluated),
                    per(&|s| s.exact_fits),
                    per(&|s| s.pruned_by_neighbours),
                    per(&|s| s.pruned_by_gap),
                    per(&|s| s.pruned_by_dual),
                    per(&|s| s.qp_steps),
                    of.len() as f64 / edits as f64
                );
            }
        }
    }
}
