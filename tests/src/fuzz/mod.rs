//! Mutation fuzzing on the stable toolchain (`tests/tests/fuzz.rs` runs it): every decoder that takes bytes from outside
//! the process ([`targets::all`]) fed real inputs mutated by [`mutate`], from a seed, on as
//! many threads as asked.
//!
//! What must hold of every input: the decoder returns (a panic is a finding), within a bound
//! (a slower input is a finding), and what it accepts obeys the target's own checks (a frame
//! decoded, encoded and decoded again is the same; a stream gives the same packets in reads
//! of any size). Memory is watched as the process's peak resident set. Inputs a decoder
//! accepts join the corpus, so the mutations reach past the first checks.
//!
//! Not coverage-guided (that needs a nightly compiler's instrumentation): what it finds,
//! it finds by volume, 10 million inputs a decoder, and by starting from real inputs.

pub mod mutate;
pub mod targets;

use mutate::Grammar;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::cell::RefCell;
use std::collections::HashSet;
use std::panic::{self, AssertUnwindSafe};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// What a decoder made of one input.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Verdict {
    /// Decoded: the input joins the corpus if it is new.
    Accepted,
    /// Refused with a typed error, as it should be.
    Refused,
}

/// One decoder and its real inputs.
#[derive(Clone, Debug)]
pub struct Target {
    /// Its name in the report and in the findings' folder.
    pub name: &'static str,
    /// How its inputs are mutated.
    pub grammar: Grammar,
    /// Real inputs, every one of which the decoder must accept.
    pub seeds: Vec<Vec<u8>>,
    /// Decodes one input; `Err` is a broken invariant (a finding).
    pub check: fn(&[u8]) -> Result<Verdict, String>,
}

/// Why an input is kept.
#[derive(Clone, Debug, PartialEq)]
pub enum FindingKind {
    /// The decoder panicked: the message and where.
    Panic(String),
    /// The decoder returned, but broke one of its target's checks.
    Broken(String),
    /// The decoder took longer than the bound.
    Slow(Duration),
    /// A seed, a real input, was refused: the corpus is stale or the decoder is wrong.
    SeedRefused,
}

/// One input that broke something.
#[derive(Clone, Debug)]
pub struct Finding {
    pub target: &'static str,
    pub kind: FindingKind,
    pub input: Vec<u8>,
}

/// How much fuzzing, and how strict.
#[derive(Clone, Debug)]
pub struct Budget {
    /// Mutated inputs per target (after the seeds).
    pub inputs_per_target: u64,
    /// Stop each target this long after it starts, whatever its count.
    pub per_target: Option<Duration>,
    /// An input that takes longer than this is a finding.
    pub slow: Duration,
    /// The run's seed; each target draws from it and its name.
    pub seed: u64,
    /// Each input is written here before it runs: an abort (out of memory, a stack overflow)
    /// cannot be caught, and this keeps the input that caused it. Slow; for one target.
    pub in_flight: Option<PathBuf>,
}

/// What one target's run did.
#[derive(Clone, Debug)]
pub struct Report {
    pub target: &'static str,
    /// Inputs tried, seeds included.
    pub inputs: u64,
    /// Of which decoded.
    pub accepted: u64,
    /// Seeds, and accepted inputs kept to mutate further.
    pub corpus: usize,
    /// The slowest input.
    pub slowest: Duration,
    /// The longest input tried, bytes.
    pub longest: usize,
    pub elapsed: Duration,
    pub findings: Vec<Finding>,
}

/// The most accepted inputs a target keeps to mutate, beside its seeds.
const CORPUS_MAX: usize = 512;

/// The most findings of one kind a target keeps (the first are the ones to read).
const FINDINGS_MAX: usize = 16;

thread_local! {
    /// The last panic's message and place, stashed by the quiet hook.
    static LAST_PANIC: RefCell<Option<String>> = const { RefCell::new(None) };
}

/// Runs `check` on `input`, a panic caught: its verdict, or the panic's message.
fn guarded(
    check: fn(&[u8]) -> Result<Verdict, String>,
    input: &[u8],
) -> Result<Result<Verdict, String>, String> {
    panic::catch_unwind(AssertUnwindSafe(|| check(input))).map_err(|payload| {
        LAST_PANIC
            .with(|p| p.borrow_mut().take())
            .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".into())
    })
}

/// Installs a panic hook that keeps the message and place instead of printing them (a
/// million mutated inputs would print a million backtraces); returns the previous hook's
/// restorer.
fn quiet_panics() -> impl FnOnce() {
    let previous = panic::take_hook();
    panic::set_hook(Box::new(|info| {
        let place = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        let message = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        LAST_PANIC.with(|p| *p.borrow_mut() = Some(format!("{message}{place}")));
    }));
    move || panic::set_hook(previous)
}

impl Target {
    /// The longest input this target is fed: four times its longest seed, and at least 4 KiB.
    pub fn max_len(&self) -> usize {
        (self.seeds.iter().map(Vec::len).max().unwrap_or(0) * 4).max(4096)
    }

    /// Fuzzes this target within `budget`.
    pub fn fuzz(&self, budget: &Budget) -> Report {
        let started = Instant::now();
        let until = budget.per_target.map(|d| started + d);
        let mut rng = ChaCha8Rng::seed_from_u64(budget.seed ^ hash_bytes(self.name.as_bytes()));
        let mut report = Report {
            target: self.name,
            inputs: 0,
            accepted: 0,
            corpus: self.seeds.len(),
            slowest: Duration::ZERO,
            longest: 0,
            elapsed: Duration::ZERO,
            findings: Vec::new(),
        };
        let mut corpus: Vec<Vec<u8>> = self.seeds.clone();
        // Hashes, not inputs: a long run accepts millions.
        let mut seen: HashSet<u64> = corpus.iter().map(|c| hash_bytes(c)).collect();
        let max_len = self.max_len();
        for seed in &self.seeds {
            if self.try_one(seed, budget, &mut report) != Some(Verdict::Accepted) {
                report.keep(self.name, FindingKind::SeedRefused, seed);
            }
        }
        for n in 0..budget.inputs_per_target {
            if n % 256 == 0 && until.is_some_and(|t| Instant::now() >= t) {
                break;
            }
            let parent = &corpus[rng.random_range(0..corpus.len())];
            let other = &corpus[rng.random_range(0..corpus.len())];
            let input = mutate::mutate(&mut rng, parent, other, self.grammar, max_len);
            if self.try_one(&input, budget, &mut report) == Some(Verdict::Accepted)
                && seen.insert(hash_bytes(&input))
            {
                if corpus.len() < self.seeds.len() + CORPUS_MAX {
                    corpus.push(input);
                } else {
                    // Full: an accepted input takes the place of another kept one.
                    let at = rng.random_range(self.seeds.len()..corpus.len());
                    corpus[at] = input;
                }
            }
        }
        report.corpus = corpus.len();
        report.elapsed = started.elapsed();
        report
    }

    /// One input: its verdict, or `None` when it broke something (kept in the report).
    fn try_one(&self, input: &[u8], budget: &Budget, report: &mut Report) -> Option<Verdict> {
        if let Some(path) = &budget.in_flight {
            // Best effort: a failed write only loses the debugging aid.
            let _ = std::fs::write(path, input);
        }
        let t0 = Instant::now();
        let outcome = guarded(self.check, input);
        let took = t0.elapsed();
        report.inputs += 1;
        report.longest = report.longest.max(input.len());
        report.slowest = report.slowest.max(took);
        if took > budget.slow {
            report.keep(self.name, FindingKind::Slow(took), input);
        }
        match outcome {
            Ok(Ok(verdict)) => {
                if verdict == Verdict::Accepted {
                    report.accepted += 1;
                }
                Some(verdict)
            }
            Ok(Err(broken)) => {
                report.keep(self.name, FindingKind::Broken(broken), input);
                None
            }
            Err(panicked) => {
                report.keep(self.name, FindingKind::Panic(panicked), input);
                None
            }
        }
    }
}

impl Report {
    fn keep(&mut self, target: &'static str, kind: FindingKind, input: &[u8]) {
        let same = self
            .findings
            .iter()
            .filter(|f| std::mem::discriminant(&f.kind) == std::mem::discriminant(&kind))
            .count();
        if same < FINDINGS_MAX {
            self.findings.push(Finding {
                target,
                kind,
                input: input.to_vec(),
            });
        }
    }
}

/// Fuzzes every target on `threads` threads, each target whole on one; reports in the
/// targets' order.
pub fn fuzz_all(targets: &[Target], budget: &Budget, threads: usize) -> Vec<Report> {
    let restore = quiet_panics();
    let next = AtomicUsize::new(0);
    let reports: Mutex<Vec<Option<Report>>> = Mutex::new(vec![None; targets.len()]);
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(target) = targets.get(i) else {
                    break;
                };
                let report = target.fuzz(budget);
                reports.lock().unwrap_or_else(|e| e.into_inner())[i] = Some(report);
            });
        }
    });
    restore();
    reports
        .into_inner()
        .unwrap_or_else(|e| e.into_inner())
        .into_iter()
        .flatten()
        .collect()
}

/// Replays every kept input under `folder/<target name>/` through its target: the inputs that
/// found bugs, as regression tests. Returns the findings (none when all are fixed) and how
/// many inputs were replayed.
pub fn replay_kept(targets: &[Target], folder: &Path, slow: Duration) -> (Vec<Finding>, usize) {
    let restore = quiet_panics();
    let budget = Budget {
        inputs_per_target: 0,
        per_target: None,
        slow,
        seed: 0,
        in_flight: None,
    };
    let mut findings = Vec::new();
    let mut replayed = 0;
    for target in targets {
        let Ok(entries) = std::fs::read_dir(folder.join(folder_name(target.name))) else {
            continue;
        };
        let mut report = Report {
            target: target.name,
            inputs: 0,
            accepted: 0,
            corpus: 0,
            slowest: Duration::ZERO,
            longest: 0,
            elapsed: Duration::ZERO,
            findings: Vec::new(),
        };
        for path in entries.filter_map(|e| e.ok().map(|e| e.path())) {
            if let Ok(input) = std::fs::read(&path) {
                target.try_one(&input, &budget, &mut report);
                replayed += 1;
            }
        }
        findings.extend(report.findings);
    }
    restore();
    (findings, replayed)
}

/// A target's folder name: its name, lower case, spaces as dashes.
pub fn folder_name(target: &str) -> String {
    target
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_lowercase()
            } else {
                '-'
            }
        })
        .collect()
}

/// Writes each finding's input to `folder/<target>/<kind>-<hash>.bin`; returns the paths.
pub fn save(findings: &[Finding], folder: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut paths = Vec::new();
    for f in findings {
        let dir = folder.join(folder_name(f.target));
        std::fs::create_dir_all(&dir)?;
        let kind = match f.kind {
            FindingKind::Panic(_) => "panic",
            FindingKind::Broken(_) => "broken",
            FindingKind::Slow(_) => "slow",
            FindingKind::SeedRefused => "seed",
        };
        let path = dir.join(format!("{kind}-{:016x}.bin", hash_bytes(&f.input)));
        std::fs::write(&path, &f.input)?;
        paths.push(path);
    }
    Ok(paths)
}

/// FNV-1a, 64 bits: names a target's stream of the seed, and an input.
pub(crate) fn hash_bytes(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// The process's resident set now and at its peak, KiB (Linux; `None` elsewhere).
pub fn rss_kib() -> Option<(u64, u64)> {
    fleet_swarm::proc_usage(None).map(|u| (u.rss_kib, u.peak_rss_kib))
}

/// The report as a Markdown table.
pub fn table(reports: &[Report]) -> String {
    let mut out = String::from(
        "| decoder | inputs | accepted | corpus | longest (B) | slowest (ms) | inputs/s | findings |\n|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let rate = r.inputs as f64 / r.elapsed.as_secs_f64().max(1e-9);
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.2} | {:.0} | {} |\n",
            r.target,
            r.inputs,
            r.accepted,
            r.corpus,
            r.longest,
            r.slowest.as_secs_f64() * 1e3,
            rate,
            r.findings.len()
        ));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn picky(bytes: &[u8]) -> Result<Verdict, String> {
        if bytes.contains(&b'!') {
            panic!("a bang");
        }
        if bytes.contains(&b'?') {
            return Err("a broken check".into());
        }
        Ok(if bytes.starts_with(b"ok") {
            Verdict::Accepted
        } else {
            Verdict::Refused
        })
    }

    #[test]
    fn panics_broken_checks_and_refused_seeds_are_findings() {
        let target = Target {
            name: "picky",
            grammar: Grammar::Binary,
            seeds: vec![b"ok then".to_vec(), b"no".to_vec()],
            check: picky,
        };
        let budget = Budget {
            inputs_per_target: 20_000,
            per_target: None,
            slow: Duration::from_secs(10),
            seed: 3,
            in_flight: None,
        };
        let reports = fuzz_all(std::slice::from_ref(&target), &budget, 1);
        let r = &reports[0];
        assert_eq!(r.inputs, 20_002);
        assert!(r.accepted > 0 && r.corpus > 2, "{r:?}");
        let kinds: Vec<_> = r.findings.iter().map(|f| &f.kind).collect();
        assert!(kinds.contains(&&FindingKind::SeedRefused));
        assert!(kinds
            .iter()
            .any(|k| matches!(k, FindingKind::Panic(m) if m.contains("a bang"))));
        assert!(kinds.iter().any(|k| matches!(k, FindingKind::Broken(_))));
        // The same seed finds the same inputs.
        let again = fuzz_all(std::slice::from_ref(&target), &budget, 1);
        assert_eq!(again[0].accepted, r.accepted);
    }
}
