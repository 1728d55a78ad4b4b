//! The fuzzing run: every decoder, for `FLEET_FUZZ_SECONDS` (60 by default, the CI run) or
//! for `FLEET_FUZZ_INPUTS` mutated inputs each (the 10-million run of BENCHMARKS.md), from
//! `FLEET_FUZZ_SEED`. The test profile keeps overflow checks on, so arithmetic that would
//! wrap on a hostile input panics here and is found.
//!
//! ```sh
//! cargo test -p system-tests --test fuzz -- --nocapture                        # a minute
//! FLEET_FUZZ_INPUTS=10000000 cargo test -p system-tests --test fuzz -- --nocapture
//! ```
//!
//! `FLEET_FUZZ_ONLY=NAME` fuzzes the decoders whose name contains NAME; an abort (out of
//! memory, a stack overflow) takes the process down before its input can be kept, so
//! `FLEET_FUZZ_LAST_INPUT=FILE` writes each input there before it runs.
//!
//! A finding's input is written under `target/tmp/fuzz-findings/<decoder>/`; once its bug is
//! fixed, it moves to `tests/fuzz/regressions/<decoder>/`, which every run replays first.

use std::path::Path;
use std::time::{Duration, Instant};
use system_tests::fuzz::{
    fuzz_all, replay_kept, rss_kib, save, table, targets, Budget, FindingKind,
};

fn env_u64(name: &str) -> Option<u64> {
    std::env::var(name).ok().map(|v| {
        v.parse()
            .unwrap_or_else(|_| panic!("{name}={v:?} is not a whole number"))
    })
}

/// Any single input slower than this is a finding. Frames decode in microseconds and the
/// largest file (a 2048-beam scan) in about a millisecond; a second is a hang, on any
/// machine.
const SLOW: Duration = Duration::from_secs(1);

/// The process's peak resident set may not pass this, KiB: a decoder that trusts a length
/// and allocates it would.
const RSS_BOUND_KIB: u64 = 1024 * 1024;

#[test]
fn every_decoder_survives_mutated_inputs() {
    // FLEET_FUZZ_ONLY: the targets whose name contains it.
    let only = std::env::var("FLEET_FUZZ_ONLY").unwrap_or_default();
    let targets: Vec<_> = targets::all()
        .into_iter()
        .filter(|t| t.name.contains(only.as_str()))
        .collect();
    let regressions = Path::new(env!("CARGO_MANIFEST_DIR")).join("fuzz/regressions");
    let (fixed, replayed) = replay_kept(&targets, &regressions, SLOW);
    assert!(
        fixed.is_empty(),
        "kept inputs break again: {:?}",
        fixed
            .iter()
            .map(|f| (&f.target, &f.kind))
            .collect::<Vec<_>>()
    );

    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let (inputs_per_target, per_target) = match env_u64("FLEET_FUZZ_INPUTS") {
        Some(n) => (n, None),
        None => {
            // A time budget is shared out: each target gets its slice of the threads' seconds.
            let seconds = env_u64("FLEET_FUZZ_SECONDS").unwrap_or(60);
            let per_target_s = seconds as f64 * threads as f64 / targets.len() as f64;
            (u64::MAX, Some(Duration::from_secs_f64(per_target_s)))
        }
    };
    let budget = Budget {
        inputs_per_target,
        per_target,
        slow: SLOW,
        seed: env_u64("FLEET_FUZZ_SEED").unwrap_or(20_261_225),
        in_flight: std::env::var_os("FLEET_FUZZ_LAST_INPUT").map(Into::into),
    };
    let rss_before = rss_kib();
    let started = Instant::now();
    let reports = fuzz_all(&targets, &budget, threads);
    let rss_after = rss_kib();
    let findings: Vec<_> = reports.iter().flat_map(|r| r.findings.clone()).collect();
    eprintln!(
        "{}\n{} decoders, {} inputs in {:.1} s on {threads} threads, seed {}; {replayed} kept inputs replayed; RSS (now, peak) {:?} -> {:?} KiB",
        table(&reports),
        reports.len(),
        reports.iter().map(|r| r.inputs).sum::<u64>(),
        started.elapsed().as_secs_f64(),
        budget.seed,
        rss_before,
        rss_after,
    );
    if !findings.is_empty() {
        let folder = Path::new(env!("CARGO_TARGET_TMPDIR")).join("fuzz-findings");
        let paths = save(&findings, &folder).expect("the findings are written");
        for (f, p) in findings.iter().zip(&paths) {
            let what = match &f.kind {
                FindingKind::Panic(m) => format!("panic: {m}"),
                FindingKind::Broken(m) => format!("broken: {m}"),
                FindingKind::Slow(t) => format!("slow: {t:?}"),
                FindingKind::SeedRefused => {
                    "a seed refused (a wire version bump? re-capture with tests/fuzz/corpus/capture.py)"
                        .into()
                }
            };
            eprintln!("{}: {what}\n  input: {}", f.target, p.display());
        }
        panic!(
            "{} findings; inputs under {}",
            findings.len(),
            folder.display()
        );
    }
    if let Some((_, peak)) = rss_after {
        assert!(peak < RSS_BOUND_KIB, "peak RSS {peak} KiB");
    }
    for r in &reports {
        assert!(r.accepted >= 1, "{}: nothing decoded", r.target);
    }
}
