//! Planning through the real robot's clock: a command is computed for a scan, reaches the base
//! a delay later, is held for a while, and the base reaches its speed at a bounded rate. The
//! clearance controller plans for that, not for the instant of the scan.
//!
//! # The timeline
//!
//! A scan is stamped `t0` (its revolution's end; its beams were taken over the revolution
//! before). The robot's odometry gives its pose and velocity `u0` at or before `t0`. The
//! command `u` computed for it takes effect at the base at `t0 + d`, `d` in
//! `[command_delay_min_s, command_delay_max_s]` (the planner's deadline bounds it: the agent
//! refuses later ones), or never (lost). The agent drives it until a newer command takes over,
//! or for `hold_s` after it arrived, then stops the base. The base moves from one velocity to
//! the next under `linear_accel_mps2` and `angular_accel_radps2`.
//!
//! # What the planner does with it
//!
//! 1. **De-skew** ([`crate::perception::deskew`]). Beam `b` of `n` was taken `(1 - b / n) T` before `t0`, `T` the
//!    LiDAR's revolution time ([`proto::lidar::LidarModel::rate_hz`]), from the pose the
//!    robot had then: `t0`'s pose moved back along the arc of `u0`. Each point is moved to
//!    where that pose puts it, rather than where `t0`'s pose would.
//! 2. **Predict** ([`predict`]). The pose at `t0` is the odometry's moved on by `u0` over the
//!    time from the odometry's stamp to `t0`, and the rows are written at the pose a further
//!    `command_delay_s` on (the expected delay): the pose at which the command will start to
//!    act. Neighbours are moved on to the same instant.
//! 3. **Check the command's whole life** ([`Life`]). The QP's rows are the continuous-time
//!    condition `dh/dt >= -alpha h` at one pose. Over the interval the command acts, the pose
//!    follows the base's ramp from `u0` to `u`, then `u`, then the agent's stop at the hold's
//!    end and the ramp down to rest. That motion is integrated from the pose at the earliest
//!    and at the latest delay, and every barrier that the motion could reach is evaluated
//!    exactly every `check_interval_s` along each. A command under which some barrier would go
//!    below `sample_allowance_m` (below), or below its value at the start where that is lower
//!    already, is scaled down, `v` and `omega` together, until none does: halves, then a stop.
//!    A stop is the end of the ladder whether or not it passes. For each of the fleet's
//!    robots, the check bounds this robot's own approach along the line of centres, from the
//!    planned state, by its share of the pair's barrier less the allowance (nothing, when that
//!    is not positive): two robots that both keep within their shares, summing to at most 1,
//!    keep the pair's barrier, whatever each does within its own.
//!
//! # Why this holds `h >= 0` between planning steps
//!
//! Assumptions: (a) every obstacle model is convex, so that the distance `d` from a point
//! outside it is a convex function of the point (so is the distance between two discs'
//! centres); (b) obstacles stand still over a command's life, other robots run the same
//! check (below); (c) the base follows the unicycle model with the velocity ramps above
//! and the delay is within its bounds; (d) the pose and the obstacles are where the planner
//! believes: range noise, odometry drift and the models' fit are what `clearance_margin_m`
//! covers (0.03 m by default), not this module.
//!
//! - *Between two checked instants.* Along any motion of the body centre `c(t)`,
//!   `h(t) = d(c(t)) - k`, `h'' = c'^T H c' + grad d . c''` with `H >= 0` by (a), and
//!   `|c''| <= |omega| |c'| + a_lin + |o| a_ang` for a unicycle point at offset `o` (the
//!   centripetal term and the ramps), `|grad d| = 1`. So `h'' >= -kappa` with `kappa` that
//!   bound at the settings' limits, and a function with `h'' >= -kappa` lies at most
//!   `kappa dt^2 / 8` below the lower of its values at two instants `dt` apart. The check
//!   asks every sample for `h >= sample_allowance_m = kappa dt^2 / 8`, so `h >= 0` holds in
//!   between: 1.0 mm with the defaults (0.05 s between checks). A barrier that starts under
//!   the allowance is only kept from falling at the samples, so in between it may dip up to
//!   the allowance below its start.
//! - *Over the delay.* Until `u` takes effect the base drives the previous command, whose
//!   own life was checked the same way from its own earliest and latest start, and that life
//!   lasts until the new command takes over or the agent stops the base, the stop included.
//!   A lost command changes nothing of this: the previous one runs out and the base stops,
//!   as its check assumed.
//! - *Delays between the extremes.* The earliest and the latest start are checked; a start in
//!   between lies on the arc of `u0` between them, and its motion differs from theirs by the
//!   share of the ramp the later start shifts. This is not checked separately; with the
//!   defaults the two checked motions are 0.15 s apart at most.
//! - *Stopping stays feasible.* A stop from a state the previous command's check passed
//!   follows that command's own ramp-down earlier, along the same arc up to the ramps'
//!   difference: the QP's rows admit it at every safe state (`u = 0` satisfies every row with
//!   `h >= 0`), and scaling the QP's answer towards it keeps every row (the rows are linear
//!   and hold at both ends).
//!
//! - *Between robots.* The pair's distance is at least its projection on the line of centres
//!   at the planned instant, which falls by at most the sum of the two robots' approaches
//!   along it. Each approach is linear in the body centre, so between samples it rises at most
//!   `sample_allowance_m` above the larger sampled value, which the budget leaves out. This
//!   needs the two robots planned at the same instant with the same timing (lockstep); on real
//!   robots their scans are apart by up to a revolution, and each bounds its approach along
//!   the line it saw then, which the pair's motion meanwhile turns.
//!
//! Not covered here: two robots planned at different instants (above), obstacles that
//! move (other than the fleet's robots), a base that does not follow its command (slip, a wheel
//! blocked), delays past the deadline (the agent refuses them), and the error of the pose
//! itself (drift), which the margin must absorb.

use super::SafetySettings;
use proto::{step_toward, LaserScan, Pose2};

/// How commands reach the base and how scans are taken. Defaults: a TurtleBot3 Burger behind
/// this project's agent.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct TimingSettings {
    /// Expected time from a scan's stamp to its command taking effect at the base, s: the
    /// rows are written at the pose this far ahead. Default 0.076, the middle of the window
    /// below.
    pub command_delay_s: f64,
    /// Shortest time from a scan's stamp to its command at the base, s. Default 0.002.
    pub command_delay_min_s: f64,
    /// Longest, s: the planner's deadline, after which the agent refuses a command.
    /// Default 0.15.
    pub command_delay_max_s: f64,
    /// The agent's hold: the longest it drives one command without a newer one, s.
    /// Default 0.3.
    pub hold_s: f64,
    /// The base's linear acceleration limit, m/s^2. Default 2.5 (turtlebot3_navigation2's
    /// `burger.yaml`, velocity smoother).
    pub linear_accel_mps2: f64,
    /// The base's angular acceleration limit, rad/s^2. Default 3.2 (the same file).
    pub angular_accel_radps2: f64,
    /// Time between the instants of a command's life at which the barriers are checked, s;
    /// 0 turns the check off. Default 0.05: 1.0 mm of `sample_allowance_m` with the Burger's
    /// limits.
    pub check_interval_s: f64,
    /// Correct the scan's skew from the odometry's velocity over the revolution, when the
    /// LiDAR model is known (`perception.lidar`). Default true.
    pub deskew: bool,
}

impl Default for TimingSettings {
    fn default() -> Self {
        Self {
            command_delay_s: 0.076,
            command_delay_min_s: 0.002,
            command_delay_max_s: 0.15,
            hold_s: 0.3,
            linear_accel_mps2: 2.5,
            angular_accel_radps2: 3.2,
            check_interval_s: 0.05,
            deskew: true,
        }
    }
}

impl TimingSettings {
    /// A robot whose scans are taken in an instant and whose commands take effect at their
    /// scan's instant, at once (the simulator's `ideal` profile): no prediction, no de-skew,
    /// and a life of the hold alone.
    pub const INSTANT: Self = Self {
        command_delay_s: 0.0,
        command_delay_min_s: 0.0,
        command_delay_max_s: 0.0,
        hold_s: 0.3,
        linear_accel_mps2: 1e6,
        angular_accel_radps2: 1e6,
        check_interval_s: 0.05,
        deskew: false,
    };

    /// The fields that must be positive, named as settings files write them.
    pub fn positive_fields(&self) -> [(&'static str, f64); 2] {
        [
            ("timing.linear_accel_mps2", self.linear_accel_mps2),
            ("timing.angular_accel_radps2", self.angular_accel_radps2),
        ]
    }

    /// The fields that must be non-negative.
    pub fn non_negative_fields(&self) -> [(&'static str, f64); 5] {
        [
            ("timing.check_interval_s", self.check_interval_s),
            ("timing.command_delay_s", self.command_delay_s),
            ("timing.command_delay_min_s", self.command_delay_min_s),
            ("timing.command_delay_max_s", self.command_delay_max_s),
            ("timing.hold_s", self.hold_s),
        ]
    }

    /// Why the delays are not a window around the expected one, if they are not.
    pub fn window_error(&self) -> Option<String> {
        let (lo, mid, hi) = (
            self.command_delay_min_s,
            self.command_delay_s,
            self.command_delay_max_s,
        );
        (!(lo <= mid && mid <= hi)).then(|| {
            format!(
                "must satisfy command_delay_min_s <= command_delay_s <= command_delay_max_s, got {lo} <= {mid} <= {hi}"
            )
        })
    }

    /// Whether commands are checked over their life (`check_interval_s` above 0; validation
    /// refuses NaN).
    pub fn checks_life(&self) -> bool {
        self.check_interval_s > 0.0
    }

    /// The longest a command may move the robot after it took effect: the hold, then the
    /// ramp down to rest from the fastest speed, s.
    pub fn longest_life_s(&self, s: &SafetySettings) -> f64 {
        let stop_s = (s.cruise_speed_mps / self.linear_accel_mps2)
            .max(s.omega_max_radps / self.angular_accel_radps2);
        self.hold_s + stop_s
    }

    /// What each checked instant must keep above the margin so that `h >= 0` holds between
    /// instants: `kappa dt^2 / 8`, m (the module's derivation).
    ///
    /// A ramp faster than the interval (an ideal base's jump) counts as the change of speed it
    /// can make within one interval: at most twice the fastest speed.
    pub fn sample_allowance_m(&self, s: &SafetySettings) -> f64 {
        let dt = self.check_interval_s;
        if !self.checks_life() {
            return 0.0;
        }
        let o = s.footprint_offset_m.abs();
        let speed = s.cruise_speed_mps + o * s.omega_max_radps;
        let linear = self.linear_accel_mps2.min(2.0 * s.cruise_speed_mps / dt);
        let angular = self.angular_accel_radps2.min(2.0 * s.omega_max_radps / dt);
        let kappa = s.omega_max_radps * speed + linear + o * angular;
        kappa * dt * dt / 8.0
    }
}

/// When the command will take effect, as the clearance controller needs it: the state it is
/// given is the pose at the expected delay; the life check starts from the earliest and the
/// latest.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Motion {
    /// The base's velocity `(v, omega)` until the command takes effect (the odometry's).
    pub velocity: (f64, f64),
    /// The earliest and the latest delay less the expected one, s: the starts of the life
    /// check are the state moved on by these along `velocity`.
    pub start_offsets_s: [f64; 2],
    /// How far the state is ahead of the scan's stamp, s: the neighbours, aged to the
    /// stamp, are moved on by this much more.
    pub ahead_s: f64,
}

impl Motion {
    /// A robot at rest, its command applied at once.
    pub const AT_REST: Motion = Motion {
        velocity: (0.0, 0.0),
        start_offsets_s: [0.0; 2],
        ahead_s: 0.0,
    };

    /// For a robot at `pose` at the scan's stamp driving `velocity`, under `t`: the state to
    /// plan at (the pose at the expected delay) and the motion.
    pub fn ahead(pose: &Pose2, velocity: (f64, f64), t: &TimingSettings) -> (Pose2, Self) {
        (
            predict(pose, velocity, t.command_delay_s),
            Self {
                velocity,
                start_offsets_s: [
                    t.command_delay_min_s - t.command_delay_s,
                    t.command_delay_max_s - t.command_delay_s,
                ],
                ahead_s: t.command_delay_s,
            },
        )
    }

    /// The life check's starts for a robot planned at `state`.
    pub fn starts(&self, state: &Pose2) -> [Pose2; 2] {
        self.start_offsets_s
            .map(|dt_s| predict(state, self.velocity, dt_s))
    }
}

/// The robot's odometry as the planner gets it: pose, velocity, and when.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Odometry {
    pub pose: Pose2,
    pub v_mps: f64,
    pub omega_radps: f64,
    /// Robot clock, ns.
    pub stamp_ns: u64,
}

impl Odometry {
    /// A robot standing at `pose` at `stamp_ns`.
    pub fn at_rest(pose: Pose2, stamp_ns: u64) -> Self {
        Self {
            pose,
            v_mps: 0.0,
            omega_radps: 0.0,
            stamp_ns,
        }
    }

    /// Its pose at `stamp_ns` (robot clock), moved on (or back) along its velocity's arc.
    /// Odometry more than a second away from `stamp_ns` is not moved further than a second.
    pub fn pose_at(&self, stamp_ns: u64) -> Pose2 {
        let dt_s = (stamp_ns as f64 - self.stamp_ns as f64) * 1e-9;
        predict(
            &self.pose,
            (self.v_mps, self.omega_radps),
            dt_s.clamp(-1.0, 1.0),
        )
    }
}

impl From<Pose2> for Odometry {
    /// A robot standing at `pose`: what a stamp says does not matter then.
    fn from(pose: Pose2) -> Self {
        Self::at_rest(pose, 0)
    }
}

/// `pose` after `dt_s` at `velocity` (`(v, omega)`), along its exact arc.
pub fn predict(pose: &Pose2, velocity: (f64, f64), dt_s: f64) -> Pose2 {
    if velocity == (0.0, 0.0) || dt_s == 0.0 {
        return *pose;
    }
    pose.along_arc(velocity.0, velocity.1, dt_s)
}

/// The beams' revolution time the planner assumes for `scan` from `lidar`, s: 0 (an instant)
/// when the model is unknown or de-skewing is off.
pub fn revolution_s(
    scan: &LaserScan,
    lidar: Option<proto::lidar::LidarModel>,
    t: &TimingSettings,
) -> f64 {
    match lidar {
        Some(model) if t.deskew && !scan.ranges_m.is_empty() => 1.0 / model.rate_hz(),
        _ => 0.0,
    }
}

/// A command's life from one start: the wheel-axis poses at the checked instants.
#[derive(Debug, Default)]
pub struct Life {
    /// `(seconds after the start, pose)`: the start, then one every `check_interval_s` until
    /// the base is at rest after the hold.
    pub samples: Vec<(f64, Pose2)>,
}

impl Life {
    /// Fills `self` with the poses of a command `u` taking effect at `start` with the base at
    /// `u0`: the ramp to `u`, `u` until the hold ends, the ramp down to rest. Empty when the
    /// check is off.
    pub fn trace(
        &mut self,
        start: &Pose2,
        u0: (f64, f64),
        u: (f64, f64),
        t: &TimingSettings,
        s: &SafetySettings,
    ) {
        self.samples.clear();
        if !t.checks_life() {
            return;
        }
        const SUBSTEPS: usize = 4;
        let dt = t.check_interval_s / SUBSTEPS as f64;
        // Whatever `u0` (a measured speed may exceed the settings'), the ramps end by then.
        let faster = (u0.0.abs() / t.linear_accel_mps2).max(u0.1.abs() / t.angular_accel_radps2);
        let last_s = t.longest_life_s(s) + faster + t.check_interval_s;
        let (mut pose, mut vel) = (*start, u0);
        let mut time_s = 0.0;
        self.samples.push((time_s, pose));
        while time_s < last_s && !(time_s >= t.hold_s && vel == (0.0, 0.0)) {
            for _ in 0..SUBSTEPS {
                let target = if time_s < t.hold_s { u } else { (0.0, 0.0) };
                let next = (
                    step_toward(vel.0, target.0, t.linear_accel_mps2 * dt),
                    step_toward(vel.1, target.1, t.angular_accel_radps2 * dt),
                );
                // The mean of the step's two speeds: the ramp's distance, exactly when straight.
                let mean = (0.5 * (vel.0 + next.0), 0.5 * (vel.1 + next.1));
                pose = predict(&pose, mean, dt);
                vel = next;
                time_s += dt;
            }
            self.samples.push((time_s, pose));
        }
    }
}

#[cfg(test)]
mod tests;
