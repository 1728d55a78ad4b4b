//! The progress watch of the clearance controller: a robot that makes no progress along its
//! way to the goal first backs off and turns (recovery), and after long enough gives up and
//! says so (`stuck`), rather than pacing or standing in front of a wall until someone looks.
//!
//! Progress is either of two things: the guidance's way to the goal
//! ([`super::guidance::Guidance`]'s `way_m`, the straight line when the grid has none) shrinks
//! below the shortest seen, or the robot enters ground it has not been on since it was given
//! the goal (cells of `visit_cell_m`). The straight-line distance would not do: the way round a
//! wall is longer than the line through it, and the way itself grows when the view shows a
//! wall across it, so following a detour found late would look like no progress. New ground
//! is what a detour gains and what pacing, waiting and turning on the spot do not. New ground
//! counts only while the grid holds a way to the goal: with none (a goal inside a closed pen),
//! circling the obstacle would cover new ground for ever. The
//! watch only shapes the reference and the speed bounds: safety still comes from the barrier
//! rows, which hold backwards as forwards (the LiDAR sees all round).

/// Settings of the progress watch.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct ProgressSettings {
    /// The way to the goal must shrink by this much to count as progress, m. Default 0.15.
    pub progress_m: f64,
    /// Side of the cells of ground the robot has been on, m: entering one it has not been
    /// on counts as progress. Default 0.3.
    pub visit_cell_m: f64,
    /// No progress for this long starts a recovery, s. Default 10.
    pub stall_s: f64,
    /// How long a recovery backs off and turns, s. Default 2.5.
    pub recover_s: f64,
    /// Backing-off speed of a recovery, m/s, at most the cruise speed (the barrier rows are
    /// culled by what cruise speed can do). Default 0.08.
    pub reverse_speed_mps: f64,
    /// No progress for this long gives up: the robot stops with status `stuck` until it is
    /// sent a goal again, s. Default 45 (the time a robot may wait its turn at a door).
    pub give_up_s: f64,
}

impl Default for ProgressSettings {
    fn default() -> Self {
        Self {
            progress_m: 0.15,
            visit_cell_m: 0.3,
            stall_s: 10.0,
            recover_s: 2.5,
            reverse_speed_mps: 0.08,
            give_up_s: 45.0,
        }
    }
}

impl ProgressSettings {
    /// Fields that must be positive, with their names as the settings file spells them.
    pub(crate) fn positive_fields(&self) -> [(&'static str, f64); 6] {
        [
            ("progress.progress_m", self.progress_m),
            ("progress.visit_cell_m", self.visit_cell_m),
            ("progress.stall_s", self.stall_s),
            ("progress.recover_s", self.recover_s),
            ("progress.reverse_speed_mps", self.reverse_speed_mps),
            ("progress.give_up_s", self.give_up_s),
        ]
    }
}

/// What the watch says the controller should do this step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Follow the way to the goal.
    Drive,
    /// Back off and turn towards the way.
    Recover,
    /// Given up on this goal: stop.
    Stuck,
}

/// Most cells of visited ground kept; past it the watch forgets them all (and counts only
/// the way's progress until it has seen as many again). 0.3 m cells: a 300 x 300 m area.
const MAX_VISITED: usize = 1 << 20;

/// The watch's state, kept per robot.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ProgressWatch {
    goal: Option<[f64; 2]>,
    /// Cells of ground the robot has been on since it was given the goal.
    visited: std::collections::HashSet<(i64, i64)>,
    /// Shortest way seen since the last progress, m, and when progress was last made, s.
    best_m: f64,
    progress_at_s: f64,
    /// When the current stall began to count (the last progress or the end of the last
    /// recovery), s.
    stall_from_s: f64,
    recover_until_s: Option<f64>,
    stuck: bool,
    /// When the watch last looked, s: time it did not see (at the goal, a sensor fault) is
    /// not time without progress.
    last_s: f64,
    /// Recoveries started, over the watch's life.
    pub recoveries: u64,
}

impl ProgressWatch {
    /// The mode for a robot at `position` (world frame, m) whose way to `goal` is `way_m`
    /// long at `now_s`; `way_found` says whether the guidance found one (else `way_m` is the
    /// straight line).
    #[allow(clippy::too_many_arguments)]
    pub fn observe(
        &mut self,
        goal: [f64; 2],
        way_m: f64,
        way_found: bool,
        position: [f64; 2],
        now_s: f64,
        s: &ProgressSettings,
    ) -> Mode {
        let cell = (
            (position[0] / s.visit_cell_m).floor() as i64,
            (position[1] / s.visit_cell_m).floor() as i64,
        );
        if self.goal != Some(goal) || !now_s.is_finite() || now_s < self.progress_at_s {
            // A new goal (or a clock that went back) starts afresh.
            self.visited.clear();
            self.visited.insert(cell);
            self.goal = Some(goal);
            self.best_m = way_m;
            self.progress_at_s = now_s;
            self.stall_from_s = now_s;
            self.recover_until_s = None;
            self.stuck = false;
            self.last_s = now_s;
            return Mode::Drive;
        }
        if self.stuck {
            return Mode::Stuck;
        }
        // A pause of more than a second (the robot stood at its goal, or its scans were
        // refused) moves every mark on by as much.
        let pause_s = now_s - self.last_s - 1.0;
        self.last_s = now_s;
        if pause_s > 0.0 {
            self.progress_at_s += pause_s;
            self.stall_from_s += pause_s;
            if let Some(until) = self.recover_until_s.as_mut() {
                *until += pause_s;
            }
        }
        if self.visited.len() >= MAX_VISITED {
            self.visited.clear();
        }
        // Ground backed into by a recovery is not progress: a recovery is not a way on.
        let new_ground = self.recover_until_s.is_none() && way_found && self.visited.insert(cell);
        let shorter = way_m.is_finite() && way_m <= self.best_m - s.progress_m;
        if shorter || new_ground {
            if way_m.is_finite() {
                self.best_m = self.best_m.min(way_m);
            }
            self.progress_at_s = now_s;
            self.stall_from_s = now_s;
            self.recover_until_s = None;
            return Mode::Drive;
        }
        if now_s - self.progress_at_s >= s.give_up_s {
            self.stuck = true;
            return Mode::Stuck;
        }
        if let Some(until) = self.recover_until_s {
            if now_s < until {
                return Mode::Recover;
            }
            self.recover_until_s = None;
            self.stall_from_s = now_s;
            // What the recovery gained is the new mark to beat.
            if way_m.is_finite() {
                self.best_m = self.best_m.min(way_m);
            }
        }
        if now_s - self.stall_from_s >= s.stall_s {
            self.recover_until_s = Some(now_s + s.recover_s);
            self.recoveries += 1;
            return Mode::Recover;
        }
        Mode::Drive
    }

    /// Starts afresh at the next step, as for a new goal (the goal was sent again).
    pub fn restart(&mut self) {
        self.goal = None;
    }

    /// Whether the watch has given up on its goal.
    pub fn is_stuck(&self) -> bool {
        self.stuck
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The modes over `seconds` at 5 Hz for a robot whose way shrinks at `rate_mps` as it
    /// drives at that speed, or stands still.
    fn run(rate_mps: f64, seconds: f64) -> Vec<Mode> {
        let s = ProgressSettings::default();
        let mut w = ProgressWatch::default();
        (0..(seconds * 5.0) as usize)
            .map(|k| {
                let t = k as f64 * 0.2;
                w.observe(
                    [3.0, 0.0],
                    5.0 - rate_mps * t,
                    true,
                    [rate_mps * t, 0.0],
                    t,
                    &s,
                )
            })
            .collect()
    }

    #[test]
    fn a_robot_that_progresses_drives() {
        assert!(run(0.1, 60.0).iter().all(|m| *m == Mode::Drive));
    }

    #[test]
    fn a_robot_that_stalls_recovers_then_gives_up() {
        let s = ProgressSettings::default();
        let modes = run(0.0, 60.0);
        let first = modes
            .iter()
            .position(|m| *m == Mode::Recover)
            .expect("recovers");
        assert!((first as f64 * 0.2 - s.stall_s).abs() < 0.3, "{first}");
        let stuck = modes
            .iter()
            .position(|m| *m == Mode::Stuck)
            .expect("gives up");
        assert!((stuck as f64 * 0.2 - s.give_up_s).abs() < 0.3, "{stuck}");
        assert!(modes[stuck..].iter().all(|m| *m == Mode::Stuck));
        // Drive, recover, drive again between.
        let recoveries = modes
            .windows(2)
            .filter(|w| w[0] == Mode::Drive && w[1] == Mode::Recover)
            .count();
        assert!(recoveries >= 3, "{recoveries}");
    }

    #[test]
    fn a_new_goal_starts_afresh() {
        let s = ProgressSettings::default();
        let mut w = ProgressWatch::default();
        for k in 0..300 {
            w.observe([3.0, 0.0], 5.0, true, [0.0, 0.0], k as f64 * 0.2, &s);
        }
        assert!(w.is_stuck());
        assert_eq!(
            w.observe([1.0, 0.0], 5.0, true, [0.0, 0.0], 60.0, &s),
            Mode::Drive
        );
        assert!(!w.is_stuck());
    }

    /// A way that grows (a wall found across it) and is then followed: the robot covers new
    /// ground all along, which is progress although the way stays longer than at first.
    #[test]
    fn a_longer_way_found_then_followed_is_progress() {
        let s = ProgressSettings::default();
        let mut w = ProgressWatch::default();
        for k in 0..200 {
            let t = k as f64 * 0.2;
            // 3 m at first; at 2 s the way round is found, 6 m, then followed at 0.2 m/s.
            let way = if t < 2.0 {
                3.0 - 0.2 * t
            } else {
                6.0 - 0.2 * (t - 2.0)
            };
            let mode = w.observe([3.0, 0.0], way, true, [0.0, 0.2 * t], t, &s);
            assert_eq!(mode, Mode::Drive, "at {t} s");
        }
    }

    /// Pacing back and forth over the same ground, with a way that swings between two
    /// lengths, is no progress.
    #[test]
    fn pacing_is_no_progress() {
        let s = ProgressSettings::default();
        let mut w = ProgressWatch::default();
        let mut modes = Vec::new();
        // 100 s: the first swing (25 s) finds the shortest way, then 45 s give up.
        for k in 0..500 {
            let t = k as f64 * 0.2;
            let phase = (t / 4.0).sin();
            modes.push(w.observe([3.0, 0.0], 4.0 + phase, true, [0.5 * phase, 0.0], t, &s));
        }
        assert!(modes.contains(&Mode::Recover));
        assert_eq!(modes.last(), Some(&Mode::Stuck));
    }

    /// Circling an obstacle round a goal no way reaches covers new ground, and is still no
    /// progress.
    #[test]
    fn new_ground_without_a_way_is_no_progress() {
        let s = ProgressSettings::default();
        let mut w = ProgressWatch::default();
        let mut last = Mode::Drive;
        for k in 0..400 {
            let t = k as f64 * 0.2;
            // A 3 m circle at 0.2 m/s, the straight line to the goal at its centre 3 m.
            let a = t * 0.2 / 3.0;
            last = w.observe(
                [0.0, 0.0],
                3.0,
                false,
                [3.0 * a.cos(), 3.0 * a.sin()],
                t,
                &s,
            );
        }
        assert_eq!(last, Mode::Stuck);
    }
}
