//! The QP of eq. (11) alone, 1 to 10 obstacle rows: a fresh Clarabel solver per step, one
//! kept between steps and updated in place, and the exact closed form. Then the clearance
//! controller's QP over `[v, omega]`, 1 to 30 rows: exact (polygon clipping) and a kept
//! Clarabel solver.
//!
//! `cargo bench -p planner-core --bench qp`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use planner_core::safety::{
    solve_exact, solve_qp, solve_vw_exact, QpProblem, QpWorkspace, VwProblem, VwWorkspace,
};
use std::hint::black_box;

/// Two problems of `rows` rows each, alternated so that every reused solve sees new data.
fn problems(rows: usize) -> [QpProblem; 2] {
    let make = |shift: f64| QpProblem {
        omega_ref: 0.8 + shift,
        omega_max: 2.84,
        h_weight: 1.0,
        p_weight: 10.0,
        clf_rhs: 1.5 - shift,
        rows: (0..rows)
            .map(|k| {
                let t = k as f64 + shift;
                ((t * 1.3).sin(), 0.5 + (t * 0.7).cos().abs())
            })
            .collect(),
    };
    [make(0.0), make(0.1)]
}

fn qp(c: &mut Criterion) {
    let mut group = c.benchmark_group("qp");
    for rows in [1usize, 3, 10] {
        let ps = problems(rows);
        group.bench_with_input(BenchmarkId::new("fresh", rows), &ps, |b, ps| {
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                solve_qp(black_box(&ps[k]))
            })
        });
        group.bench_with_input(BenchmarkId::new("reused", rows), &ps, |b, ps| {
            let mut ws = QpWorkspace::default();
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                ws.solve(black_box(&ps[k]))
            })
        });
        group.bench_with_input(BenchmarkId::new("exact", rows), &ps, |b, ps| {
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                solve_exact(black_box(&ps[k]))
            })
        });
    }
    group.finish();
}

/// Two two-input problems of `rows` rows each, every row satisfied by stopping (a safe
/// state), some binding.
fn vw_problems(rows: usize) -> [VwProblem; 2] {
    let make = |shift: f64| VwProblem {
        v_ref: 0.2,
        omega_ref: 0.8 + shift,
        v_min: 0.0,
        v_max: 0.2,
        omega_max: 2.84,
        v_weight: 25.0,
        omega_weight: 0.125,
        rows: (0..rows)
            .map(|k| {
                let t = k as f64 + shift;
                [
                    -(t * 1.3).cos(),
                    0.023 * (t * 0.7).sin(),
                    0.05 + 0.1 * (t * 0.3).sin().abs(),
                ]
            })
            .collect(),
    };
    [make(0.0), make(0.1)]
}

fn qp_vw(c: &mut Criterion) {
    let mut group = c.benchmark_group("qp_vw");
    for rows in [1usize, 10, 30] {
        let ps = vw_problems(rows);
        group.bench_with_input(BenchmarkId::new("exact", rows), &ps, |b, ps| {
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                solve_vw_exact(black_box(&ps[k]))
            })
        });
        group.bench_with_input(BenchmarkId::new("clarabel", rows), &ps, |b, ps| {
            let mut ws = VwWorkspace::default();
            let mut k = 0;
            b.iter(|| {
                k ^= 1;
                ws.solve(black_box(&ps[k]))
            })
        });
    }
    group.finish();
}

criterion_group!(benches, qp, qp_vw);
criterion_main!(benches);
