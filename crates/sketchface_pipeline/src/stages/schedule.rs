//! Correspond: which stroke point each landmark goes to, every region
//! searched with the others held (paper section 3.4). How the regions'
//! searches are scheduled is decided here, behind one function, [`assign`]:
//! two passes in turn (Gauss-Seidel; speculatively in parallel with the
//! same answers), two passes all at once (Jacobi), or a preview's one
//! region against an earlier run's search.

use sketchface_core::{Correspondence, Error, Progress, Result, Vec2, Vec3};

use super::search::{FirstSearch, Search, Start};
use crate::{HeldSearch, Speculation};

/// First-pass searches kept: two jobs' worth of ICT's five regions.
const FIRST_SEARCHES_KEPT: usize = 10;

/// Which stroke point each landmark goes to.
pub struct Assignment {
    /// Per landmark (all of them), where the search put it: on the image
    /// plane, or in 3D for the paper's modes.
    pub targets: Vec<Vec3>,
    /// Per landmark, that place's pixel.
    pub pixels: Vec<Vec2>,
    /// Each region's correspondence.
    pub found: Vec<Correspondence>,
    /// What the speculative passes did.
    pub speculation: Speculation,
}

/// How the regions' searches are scheduled.
#[derive(Clone, Copy)]
pub enum Schedule<'a> {
    /// Two passes, each region against the targets the regions before it
    /// just chose; `speculative`: the regions after a known answer search
    /// at once against guessed targets, taken only when the guess was
    /// exact ([`crate::Session::set_speculative`]).
    InTurn { speculative: bool },
    /// Two passes, every region against the previous pass's targets, on
    /// the rayon pool ([`crate::Job::regions_jacobi`]).
    Jacobi,
    /// Region `region` searched once, from what `held` (an earlier run's
    /// search) found for it, the others held at what it found for them.
    Preview { region: usize, held: &'a HeldSearch },
}

/// Every region's correspondence, scheduled by `schedule`. A region's
/// second search is skipped when the targets it holds are those of its
/// first (one region, or nothing else moved): it would find the same
/// answer.
///
/// # Errors
/// A strategy's error, or [`Error::Cancelled`].
pub fn assign(search: &Search<'_>, schedule: Schedule<'_>, progress: &dyn Progress) -> Result<Assignment> {
    let speculative = match schedule {
        Schedule::Preview { region, held } => return preview(search, region, held),
        Schedule::InTurn { speculative } => speculative,
        Schedule::Jacobi => false,
    };
    let n = search.regions.len();
    let mut passes = Passes {
        search,
        targets: search.neutral_targets(),
        found: vec![None; n],
        seen_at: vec![Vec::new(); n],
        speculation: Speculation::default(),
    };
    let mut first_answers: Vec<Vec<Vec3>> = Vec::new();
    for pass in 0..2 {
        match schedule {
            Schedule::Jacobi => passes.all_at_once(pass)?,
            _ => passes.in_turn(pass, speculative)?,
        }
        if speculative && pass == 0 {
            first_answers = (0..n).map(|k| passes.targets[search.span(k)].to_vec()).collect();
        }
        if progress.cancelled() {
            return Err(Error::Cancelled);
        }
    }
    if speculative && let Ok(mut m) = search.fit.last_targets.lock() {
        *m = (0..n)
            .filter_map(|k| {
                Some((k, search.regions[k].name.clone(), first_answers.get(k)?.clone(), passes.targets[search.span(k)].to_vec()))
            })
            .collect();
    }
    let Passes { targets, found, speculation, .. } = passes;
    let pixels = search.pixels(&targets);
    let found =
        found.into_iter().collect::<Option<Vec<_>>>().ok_or_else(|| Error::invalid("job", "a region was not solved", "report this bug"))?;
    Ok(Assignment { targets, pixels, found, speculation })
}

/// A preview's search: region `k` searched once, started from what `held`
/// found for it (the drawn stroke moves a little between previews; a
/// strategy without `correspond_near` searches from scratch), every other
/// region held at what `held` found for it. The full job on release
/// searches as a run does.
fn preview(search: &Search<'_>, k: usize, held: &HeldSearch) -> Result<Assignment> {
    let mut targets = held.targets.clone();
    let start = held.found.get(k).map_or(Start::Scratch, Start::Near);
    let c = search.region(k, &targets, start)?;
    targets[search.span(k)].copy_from_slice(&c.targets);
    let mut found = held.found.clone();
    found[k] = c;
    let pixels = search.pixels(&targets);
    Ok(Assignment { targets, pixels, found, speculation: Speculation::default() })
}

/// Whether a region (its landmarks `span`) holds every other landmark
/// where it held them before (`seen`): its search again would find the
/// same answer.
fn holds_as_before(span: std::ops::Range<usize>, seen: &[Vec3], held: &[Vec3]) -> bool {
    (0..held.len()).all(|i| span.contains(&i) || seen[i] == held[i])
}

/// What a region's turn in a pass came to.
enum Step {
    /// Its second search would hold what its first held: not searched.
    Skipped,
    /// The same first-pass problem as a kept search: its answer.
    Kept(Correspondence),
    /// Searched; in the first pass, with the problem to keep it under.
    Searched(Correspondence, Option<Box<FirstSearch>>),
}

/// The passes' state: every landmark's current target, each region's
/// answer and the targets it held when found.
struct Passes<'s, 'a> {
    search: &'s Search<'a>,
    targets: Vec<Vec3>,
    found: Vec<Option<Correspondence>>,
    seen_at: Vec<Vec<Vec3>>,
    speculation: Speculation,
}

impl Passes<'_, '_> {
    /// One region's search, the others held at `held`; the second pass
    /// starts each region from its first answer
    /// (`CorrespondenceStrategy::correspond_again`).
    fn searched(&self, k: usize, held: &[Vec3]) -> Result<Correspondence> {
        self.search.region(k, held, self.found[k].as_ref().map_or(Start::Scratch, Start::Again))
    }

    /// A pass with every region against the previous pass's targets, on
    /// the rayon pool.
    fn all_at_once(&mut self, pass: usize) -> Result<()> {
        use rayon::prelude::*;
        let held = self.targets.clone();
        let todo: Vec<usize> = (0..self.search.regions.len())
            .filter(|&k| pass == 0 || !holds_as_before(self.search.span(k), &self.seen_at[k], &held))
            .collect();
        let results: Vec<(usize, Result<Correspondence>)> = todo.par_iter().map(|&k| (k, self.searched(k, &held))).collect();
        for (k, c) in results {
            let c = c?;
            self.targets[self.search.span(k)].copy_from_slice(&c.targets);
            self.seen_at[k] = held.clone();
            self.found[k] = Some(c);
        }
        Ok(())
    }

    /// A pass in turn (Gauss-Seidel), each region against the targets the
    /// regions before it just chose, but run speculatively: the regions
    /// after one whose answer is known search at once, on the rayon pool,
    /// against a guess of what the regions between will choose (in the
    /// first pass, what they chose in the last run, kept with their
    /// searches; in the second, their first answers, which the second pass
    /// mostly keeps). A guessed search is taken only when the targets it
    /// held are, exactly, those the regions before it then chose, so every
    /// answer is the sequential one's; where a guess was wrong, the
    /// regions from there search again.
    ///
    /// The first pass's region `k` may be the edited one, whose new answer
    /// the regions after it build on: it goes alone, then the regions
    /// after it together; the second pass's regions go together from the
    /// start.
    fn in_turn(&mut self, pass: usize, speculative: bool) -> Result<()> {
        let n = self.search.regions.len();
        let guesses = if speculative { self.guesses(pass) } else { Vec::new() };
        let mut speculate = speculative && pass == 1;
        let mut k = 0;
        while k < n {
            let batch = self.batch(k, if speculate { &guesses } else { &[] });
            let (steps, kept_alone) = if batch.len() == 1 {
                let step = self.attempt(pass, k, &batch[0].1);
                // Alone, the first pass goes on in turn while a kept search
                // answers (the regions before an edited one): the first
                // region searched is the one the regions after it must see.
                let kept_alone = pass == 0 && matches!(step, Ok(Step::Kept(_)));
                (vec![step], kept_alone)
            } else {
                use rayon::prelude::*;
                (batch.par_iter().map(|(j, held)| self.attempt(pass, *j, held)).collect(), false)
            };
            k = self.take(batch, steps)?;
            speculate = speculative && (pass == 1 || !speculate);
            if pass == 0 && kept_alone {
                speculate = false;
            }
        }
        Ok(())
    }

    /// Region `k` against the current targets, then, with `guesses`, the
    /// regions after it against the targets guessed for the ones between.
    fn batch(&self, k: usize, guesses: &[Option<Vec<Vec3>>]) -> Vec<(usize, Vec<Vec3>)> {
        let mut batch = vec![(k, self.targets.clone())];
        if guesses.is_empty() {
            return batch;
        }
        let mut guessed = self.targets.clone();
        for j in k + 1..self.search.regions.len() {
            let Some(g) = &guesses[j - 1] else { break };
            guessed[self.search.span(j - 1)].copy_from_slice(g);
            batch.push((j, guessed.clone()));
        }
        batch
    }

    /// Takes a batch's answers in order while their guesses held; returns
    /// the region to go on from.
    fn take(&mut self, batch: Vec<(usize, Vec<Vec3>)>, steps: Vec<Result<Step>>) -> Result<usize> {
        let guessed = batch.len() - 1;
        let mut next = batch[0].0;
        for (at, ((j, held), step)) in batch.into_iter().zip(steps).enumerate() {
            if at > 0 && held != self.targets {
                // A guess was wrong: region `j` goes on from the targets
                // the regions before it chose.
                self.speculation.wasted += guessed + 1 - at;
                break;
            }
            if at > 0 {
                self.speculation.taken += 1;
            }
            next = j + 1;
            let c = match step? {
                Step::Skipped => continue,
                Step::Kept(c) => c,
                Step::Searched(c, key) => {
                    self.keep(j, key, &c);
                    c
                }
            };
            self.targets[self.search.span(j)].copy_from_slice(&c.targets);
            self.seen_at[j] = held;
            self.found[j] = Some(c);
        }
        Ok(next)
    }

    /// Keeps a first-pass search under its problem.
    fn keep(&self, j: usize, key: Option<Box<FirstSearch>>, c: &Correspondence) {
        if let (Some(key), Ok(mut m)) = (key, self.search.fit.first_searches.lock()) {
            m.retain(|(x, _)| x.region != j || x.name != key.name);
            if m.len() >= FIRST_SEARCHES_KEPT {
                m.remove(0);
            }
            m.push((*key, c.clone()));
        }
    }

    /// Region `k` against `held`: skipped (its second search would hold
    /// what its first held), kept (the same first-pass problem as a kept
    /// search), or searched.
    fn attempt(&self, pass: usize, k: usize, held: &[Vec3]) -> Result<Step> {
        let search = self.search;
        if pass == 1 {
            if holds_as_before(search.span(k), &self.seen_at[k], held) {
                return Ok(Step::Skipped);
            }
            return Ok(Step::Searched(self.searched(k, held)?, None));
        }
        let (r, job) = (&search.regions[k], search.job);
        let key = FirstSearch {
            region: k,
            strategy: job.strategy.clone(),
            params: job.strategy_params.clone(),
            name: r.name.clone(),
            chain: r.chain.clone(),
            partial: r.partial,
            stroke: search.strokes.0[k].clone(),
            held: held.to_vec(),
            length_scale: job.rig.length_scale(),
        };
        let kept = search.fit.first_searches.lock().ok().and_then(|m| m.iter().find(|(x, _)| *x == key).map(|(_, c)| c.clone()));
        Ok(match kept {
            Some(c) => Step::Kept(c),
            None => Step::Searched(self.search.region(k, held, Start::Scratch)?, Some(Box::new(key))),
        })
    }

    /// The speculative pass's guess of each region's targets: in the first
    /// pass, what its kept search found; in the second, what the last
    /// run's second pass chose for it when its first answer is the last
    /// run's (an edit of another stroke mostly leaves it), else its first
    /// answer.
    fn guesses(&self, pass: usize) -> Vec<Option<Vec<Vec3>>> {
        let search = self.search;
        (0..search.regions.len())
            .map(|k| {
                let name = &search.regions[k].name;
                if pass == 0 {
                    let m = search.fit.first_searches.lock().ok()?;
                    return m.iter().find(|(x, _)| x.region == k && x.name == *name).map(|(_, c)| c.targets.clone());
                }
                let first = &self.targets[search.span(k)];
                let last = search.fit.last_targets.lock().ok().and_then(|m| {
                    m.iter().find(|(i, nm, f, _)| *i == k && nm == name && f.as_slice() == first).map(|(_, _, _, t)| t.clone())
                });
                Some(last.unwrap_or_else(|| first.to_vec()))
            })
            .collect()
    }
}
