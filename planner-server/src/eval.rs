//! `planner-server eval`: every model over the same seeded random worlds, in lockstep, and
//! the figures a user picks a safety layer on. Pure but for the stopwatch handed to the runs.

use crate::perception::ModelKind;
use crate::report::median_p99_us;
use crate::sim::{self, RobotRun, SimConfig, Stopwatch};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use robot_agent::world::World;
use serde::Serialize;
use std::fmt::Write;
use std::path::Path;

/// The robot's start is (0, 0) facing the goal at (`length`, 0); obstacles are scattered
/// around that line. Start and goal are kept clear.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldParams {
    pub min_length_m: f64,
    pub max_length_m: f64,
    pub min_obstacles: usize,
    pub max_obstacles: usize,
    /// Half-width of the band around the line the obstacle centres fall in, m.
    pub band_m: f64,
    /// Obstacles' largest dimension, m.
    pub min_size_m: f64,
    pub max_size_m: f64,
    /// Free radius around start and goal, beyond the robot's body, m.
    pub clear_m: f64,
}

impl Default for WorldParams {
    fn default() -> Self {
        Self {
            min_length_m: 2.0,
            max_length_m: 3.0,
            min_obstacles: 2,
            max_obstacles: 7,
            band_m: 0.5,
            min_size_m: 0.06,
            max_size_m: 0.35,
            clear_m: 0.25,
        }
    }
}

const ROBOT_RADIUS_M: f64 = 0.105;

/// Random world number `index` of the series `seed` (the same pair, the same world).
pub fn random_world(seed: u64, index: usize, p: &WorldParams) -> World {
    let mut rng =
        ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15));
    let length = rng.random_range(p.min_length_m..=p.max_length_m);
    let goal = [length, 0.0];
    let count = rng.random_range(p.min_obstacles..=p.max_obstacles);
    let mut text = format!(
        "name = \"random-{seed}-{index}\"\nrobot_radius = {ROBOT_RADIUS_M}\n\n[lidar]\nnoise_std = 0.01\n\n"
    );
    let mut placed: Vec<([f64; 2], f64)> = Vec::new();
    let keep_out = ROBOT_RADIUS_M + p.clear_m;
    let mut attempts = 0;
    while placed.len() < count && attempts < 200 {
        attempts += 1;
        let center = [
            rng.random_range(0.3..(length - 0.3).max(0.31)),
            rng.random_range(-p.band_m..=p.band_m),
        ];
        let size = rng.random_range(p.min_size_m..=p.max_size_m);
        let reach = 0.5 * size * std::f64::consts::SQRT_2;
        let clear_of = |q: [f64; 2], r: f64| (center[0] - q[0]).hypot(center[1] - q[1]) > reach + r;
        if !(clear_of([0.0, 0.0], keep_out) && clear_of(goal, keep_out)) {
            continue;
        }
        // Obstacles may touch and close a gap: a world the planner should refuse to cross
        // is part of the test.
        if placed.iter().any(|&(c, r)| !clear_of(c, r)) {
            continue;
        }
        if rng.random_bool(0.5) {
            let (w, h) = (size, rng.random_range(0.3..=1.0) * size);
            let yaw = rng.random_range(-3.2..3.2);
            let _ = write!(
                text,
                "[[obstacles]]\nkind = \"rect\"\ncenter = [{:.4}, {:.4}]\nsize = [{w:.4}, {h:.4}]\nyaw = {yaw:.4}\n\n",
                center[0], center[1]
            );
        } else {
            let _ = write!(
                text,
                "[[obstacles]]\nkind = \"circle\"\ncenter = [{:.4}, {:.4}]\nradius = {:.4}\n\n",
                center[0],
                center[1],
                0.5 * size
            );
        }
        placed.push((center, reach));
    }
    let _ = write!(
        text,
        "[[robots]]\nid = \"tb3_0\"\nstart = [0.0, 0.0, 0.0]\ngoal = [{length:.4}, 0.0]\n"
    );
    World::from_toml(Path::new("random.toml"), &text)
        .expect("generated worlds keep start and goal clear and every value valid")
}

/// One model's figures over the worlds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelEval {
    pub model: String,
    pub worlds: usize,
    /// Reached without contact.
    pub successes: usize,
    pub success_rate: f64,
    pub contacts: usize,
    /// Over the worlds every model succeeded in.
    pub mean_path_length_m: f64,
    pub mean_time_s: f64,
    pub min_clearance_m: f64,
    /// Steps whose QP was infeasible, over all steps.
    pub qp_infeasible_rate: f64,
    pub fallback_rate: f64,
    pub plan_median_us: f64,
}

/// What `eval` produced: per model figures and the per-world outcomes.
#[derive(Clone, Debug, Serialize)]
pub struct EvalReport {
    pub scenes: usize,
    pub seed: u64,
    /// Worlds every model succeeded in (the path and time means are over these).
    pub common_successes: usize,
    pub models: Vec<ModelEval>,
}

/// Runs every model of `models` on worlds `0..scenes` of series `seed`. `progress` is
/// called after each world with the number done.
pub fn evaluate(
    scenes: usize,
    seed: u64,
    models: &[ModelKind],
    params: &WorldParams,
    config: &SimConfig,
    clock: &mut dyn Stopwatch,
    progress: &mut dyn FnMut(usize),
) -> EvalReport {
    // runs[m][w]: the run of model m in world w.
    let mut runs: Vec<Vec<RobotRun>> = models.iter().map(|_| Vec::new()).collect();
    for w in 0..scenes {
        let world = random_world(seed, w, params);
        for (m, &kind) in models.iter().enumerate() {
            let mut c = *config;
            c.perception.model = kind;
            c.seed = seed.wrapping_add(w as u64);
            let mut run = sim::run(&world, &c, clock);
            runs[m].push(run.remove(0));
        }
        progress(w + 1);
    }
    let ok = |r: &RobotRun| r.summary.reached && !r.summary.collided;
    let common: Vec<usize> = (0..scenes)
        .filter(|&w| runs.iter().all(|rs| ok(&rs[w])))
        .collect();
    let models = models
        .iter()
        .zip(&runs)
        .map(|(kind, rs)| {
            let successes = rs.iter().filter(|r| ok(r)).count();
            let steps: usize = rs.iter().map(|r| r.summary.steps).sum();
            let infeasible: usize = rs.iter().map(|r| r.summary.qp_infeasible).sum();
            let fallbacks: usize = rs.iter().map(|r| r.summary.fallbacks).sum();
            let plan_ns: Vec<u64> = rs.iter().flat_map(|r| r.plan_ns.iter().copied()).collect();
            let mean = |f: &dyn Fn(&RobotRun) -> f64| {
                if common.is_empty() {
                    f64::NAN
                } else {
                    common.iter().map(|&w| f(&rs[w])).sum::<f64>() / common.len() as f64
                }
            };
            let rate = |n: usize| {
                if steps == 0 {
                    0.0
                } else {
                    n as f64 / steps as f64
                }
            };
            ModelEval {
                model: kind.to_string(),
                worlds: rs.len(),
                successes,
                success_rate: if rs.is_empty() {
                    0.0
                } else {
                    successes as f64 / rs.len() as f64
                },
                contacts: rs.iter().filter(|r| r.summary.collided).count(),
                mean_path_length_m: mean(&|r| r.summary.path_length_m),
                mean_time_s: mean(&|r| r.summary.time_s),
                min_clearance_m: rs
                    .iter()
                    .map(|r| r.summary.min_clearance_m)
                    .fold(f64::INFINITY, f64::min),
                qp_infeasible_rate: rate(infeasible),
                fallback_rate: rate(fallbacks),
                plan_median_us: median_p99_us(&plan_ns).0,
            }
        })
        .collect();
    EvalReport {
        scenes,
        seed,
        common_successes: common.len(),
        models,
    }
}

/// The report as a Markdown table.
pub fn eval_table(r: &EvalReport) -> String {
    let mut out = format!(
        "{} random worlds, seed {}; mean path and time over the {} worlds every model solved.\n\n\
         | model | success | contacts | mean path (m) | mean time (s) | min clearance (m) | QP infeasible (% of steps) | fallbacks (% of steps) | plan median (us) |\n\
         |---|---|---|---|---|---|---|---|---|\n",
        r.scenes, r.seed, r.common_successes
    );
    for m in &r.models {
        let _ = writeln!(
            out,
            "| {} | {}/{} ({:.1}%) | {} | {:.3} | {:.2} | {:.4} | {:.2} | {:.2} | {:.1} |",
            m.model,
            m.successes,
            m.worlds,
            100.0 * m.success_rate,
            m.contacts,
            m.mean_path_length_m,
            m.mean_time_s,
            m.min_clearance_m,
            100.0 * m.qp_infeasible_rate,
            100.0 * m.fallback_rate,
            m.plan_median_us
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    struct NoClock;
    impl Stopwatch for NoClock {
        fn now_ns(&mut self) -> u64 {
            0
        }
    }

    #[test]
    fn random_worlds_are_seeded_and_keep_start_and_goal_clear() {
        let p = WorldParams::default();
        for w in 0..50 {
            let a = random_world(7, w, &p);
            let b = random_world(7, w, &p);
            assert_eq!(a.obstacles, b.obstacles);
            let start = [0.0, 0.0];
            let goal = a.robots[0].goal;
            for shape in &a.shapes {
                assert!(shape.distance_m(start) > ROBOT_RADIUS_M + 0.1, "world {w}");
                assert!(shape.distance_m(goal) > ROBOT_RADIUS_M + 0.1, "world {w}");
            }
        }
        assert_ne!(
            random_world(7, 0, &p).obstacles,
            random_world(8, 0, &p).obstacles
        );
    }

    #[test]
    fn evaluation_counts_every_world_for_every_model() {
        let models = [ModelKind::CircleMin, ModelKind::EllipseMvee];
        let mut seen = 0;
        let r = evaluate(
            3,
            1,
            &models,
            &WorldParams::default(),
            &SimConfig {
                max_time_s: 30.0,
                ..SimConfig::default()
            },
            &mut NoClock,
            &mut |n| seen = n,
        );
        assert_eq!(seen, 3);
        assert_eq!(r.models.len(), 2);
        for m in &r.models {
            assert_eq!(m.worlds, 3);
            assert!(m.successes <= 3 && m.contacts <= 3);
        }
        assert!(eval_table(&r).contains("| ellipse-mvee |"));
    }
}
