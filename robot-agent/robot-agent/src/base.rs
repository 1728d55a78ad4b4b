//! The robot base as the agent drives it, whatever the driver: where its odometry frame and
//! its LiDAR sit, its velocity limits, and when a velocity command is (re)sent. Settings are
//! the `[base]` table of `agent.toml`. Pure.

use crate::agent::OdomReading;
use proto::choice::Choice;
use proto::{burger, waffle, wrap_angle, LaserScan, Pose2};
use serde::Deserialize;
use std::f64::consts::TAU;

/// The TurtleBot3 a hardware driver drives: the defaults of `[base]`'s velocity limits and
/// LiDAR mount. Explicit `lidar_mount`, `max_linear_mps` and `max_angular_radps` win over it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RobotModel {
    /// 0.22 m/s, 2.84 rad/s, LiDAR 3.2 cm behind the wheel axis.
    #[default]
    Burger,
    /// 0.26 m/s, 1.82 rad/s, LiDAR 6.4 cm behind the wheel axis.
    Waffle,
    /// As the Waffle: the same base, limits and LiDAR; another camera.
    WafflePi,
}

/// The names settings files (serde's `kebab-case`) and `--model` use; the default first.
impl Choice for RobotModel {
    const CHOICES: &'static [(Self, &'static str, &'static str)] = &[
        (
            RobotModel::Burger,
            "burger",
            "TurtleBot3 Burger: 0.22 m/s, 2.84 rad/s, LiDAR at (-0.032, 0)",
        ),
        (
            RobotModel::Waffle,
            "waffle",
            "TurtleBot3 Waffle: 0.26 m/s, 1.82 rad/s, LiDAR at (-0.064, 0)",
        ),
        (
            RobotModel::WafflePi,
            "waffle-pi",
            "TurtleBot3 Waffle Pi: as the Waffle",
        ),
    ];
}

impl std::fmt::Display for RobotModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.choice_name())
    }
}

impl RobotModel {
    /// The model's published velocity limits (ROBOTIS e-manual, `turtlebot3_teleop`).
    pub fn limits(self) -> VelocityLimits {
        match self {
            RobotModel::Burger => VelocityLimits::BURGER,
            RobotModel::Waffle | RobotModel::WafflePi => VelocityLimits::WAFFLE,
        }
    }

    /// Where the model carries its LiDAR: `base_scan` of its URDF.
    pub fn lidar_mount(self) -> LidarMount {
        let robot_from_sensor = match self {
            RobotModel::Burger => burger::ROBOT_FROM_SENSOR,
            RobotModel::Waffle | RobotModel::WafflePi => waffle::ROBOT_FROM_SENSOR,
        };
        LidarMount { robot_from_sensor }
    }
}

/// Where the LiDAR sits on the robot: the pose of its frame in the robot's (`base_footprint`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LidarMount {
    pub robot_from_sensor: Pose2,
}

impl LidarMount {
    /// `scan`, taken from this mount, as seen from the Burger's `base_scan`: a mount that only
    /// turns is exact (the angles shift); a mount that moves re-projects each return to the
    /// beam nearest its bearing from `base_scan`, keeping the nearer return when two land on
    /// one beam and leaving beams without one empty (NaN).
    pub fn reexpress(&self, scan: LaserScan) -> LaserScan {
        let nominal = burger::ROBOT_FROM_SENSOR;
        let actual = self.robot_from_sensor;
        let yaw_rad = wrap_angle(actual.theta_rad - nominal.theta_rad);
        let moved = (actual.x_m - nominal.x_m).hypot(actual.y_m - nominal.y_m) > 1e-6;
        if !moved {
            return LaserScan {
                angle_min_rad: scan.angle_min_rad + yaw_rad,
                ..scan
            };
        }
        let nominal_from_actual = nominal.inverse().compose(&actual);
        let n = scan.ranges_m.len();
        let mut ranges_m = vec![f32::NAN; n];
        for (beam, &range_m) in scan.ranges_m.iter().enumerate() {
            if !(range_m.is_finite() && range_m > 0.0) {
                continue;
            }
            let a = scan.beam_angle_rad(beam);
            let r = f64::from(range_m);
            let (x, y) = nominal_from_actual.transform_point(r * a.cos(), r * a.sin());
            let bearing = (y.atan2(x) - scan.angle_min_rad).rem_euclid(TAU);
            let slot = (bearing / scan.angle_increment_rad).round() as usize;
            let Some(cell) = ranges_m.get_mut(slot % n.max(1)) else {
                continue;
            };
            let new_range = x.hypot(y) as f32;
            if cell.is_nan() || new_range < *cell {
                *cell = new_range;
            }
        }
        LaserScan { ranges_m, ..scan }
    }
}

impl Default for LidarMount {
    /// The Burger's `base_scan`: 3.2 cm behind the centre, facing forward.
    fn default() -> Self {
        Self {
            robot_from_sensor: burger::ROBOT_FROM_SENSOR,
        }
    }
}

/// The robot's velocity limits; commands are clamped to them before they are published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityLimits {
    pub max_linear_mps: f64,
    pub max_angular_radps: f64,
}

impl VelocityLimits {
    /// The TurtleBot3 Burger's published limits (ROBOTIS e-manual, and `turtlebot3_teleop`).
    pub const BURGER: VelocityLimits = VelocityLimits {
        max_linear_mps: burger::MAX_LINEAR_MPS,
        max_angular_radps: burger::MAX_ANGULAR_RADPS,
    };

    /// The TurtleBot3 Waffle's and Waffle Pi's published limits (the same sources).
    pub const WAFFLE: VelocityLimits = VelocityLimits {
        max_linear_mps: waffle::MAX_LINEAR_MPS,
        max_angular_radps: waffle::MAX_ANGULAR_RADPS,
    };

    /// `(v, omega)` within the limits; a non-finite input is a stop.
    pub fn clamp(&self, v_mps: f64, omega_radps: f64) -> (f64, f64) {
        if !(v_mps.is_finite() && omega_radps.is_finite()) {
            return (0.0, 0.0);
        }
        (
            v_mps.clamp(-self.max_linear_mps, self.max_linear_mps),
            omega_radps.clamp(-self.max_angular_radps, self.max_angular_radps),
        )
    }
}

/// When to publish `cmd_vel`: at every change of the commanded velocity, and, once the robot
/// has been told to stop, the zero command again every `repeat_period_ns` for
/// `stop_repeat_ns`. turtlebot3_node has no command timeout (the base drives its last command
/// for as long as turtlebot3_node runs), so a stop is the one command that must not be lost.
#[derive(Debug, Clone)]
pub struct CmdVelSchedule {
    stop_repeat_ns: u64,
    repeat_period_ns: u64,
    last: Option<(f64, f64)>,
    last_sent_ns: u64,
    stop_since_ns: Option<u64>,
}

impl CmdVelSchedule {
    pub fn new(stop_repeat_ns: u64, repeat_period_ns: u64) -> Self {
        Self {
            stop_repeat_ns,
            repeat_period_ns: repeat_period_ns.max(1),
            last: None,
            last_sent_ns: 0,
            stop_since_ns: None,
        }
    }

    /// Whether `(v, omega)`, commanded at `now_ns`, is to be published now. Call it for every
    /// command the agent gives, changed or not; it records what it lets through.
    pub fn offer(&mut self, v_mps: f64, omega_radps: f64, now_ns: u64) -> bool {
        let command = (v_mps, omega_radps);
        let is_stop = command == (0.0, 0.0);
        let changed = self.last != Some(command);
        let send = if changed {
            true
        } else if is_stop {
            let since = self.stop_since_ns.unwrap_or(now_ns);
            now_ns.saturating_sub(since) <= self.stop_repeat_ns
                && now_ns.saturating_sub(self.last_sent_ns) >= self.repeat_period_ns
        } else {
            false
        };
        if changed {
            self.stop_since_ns = is_stop.then_some(now_ns);
        }
        if send {
            self.last = Some(command);
            self.last_sent_ns = now_ns;
        }
        send
    }
}

/// The newest odometry of a hardware driver, and whether a scan may be passed on: only while
/// odometry arrived within `max_odom_age_ns`, so that no scan is planned from a stale pose.
#[derive(Debug, Clone)]
pub struct FreshOdometry {
    reading: OdomReading,
    taken_ns: Option<u64>,
    max_age_ns: u64,
}

impl FreshOdometry {
    /// Until the first reading: `world_from_odom`, at rest, and no scan passes.
    pub fn new(world_from_odom: Pose2, max_age_ns: u64) -> Self {
        Self {
            reading: OdomReading {
                pose: world_from_odom,
                v_mps: 0.0,
                omega_radps: 0.0,
            },
            taken_ns: None,
            max_age_ns,
        }
    }

    /// A reading taken at `now_ns`.
    pub fn update(&mut self, reading: OdomReading, now_ns: u64) {
        self.reading = reading;
        self.taken_ns = Some(now_ns);
    }

    pub fn reading(&self) -> OdomReading {
        self.reading
    }

    /// `scan` if the odometry is fresh at `now_ns`; otherwise `None`, the caller counts it.
    pub fn admit(&self, scan: LaserScan, now_ns: u64) -> Option<LaserScan> {
        self.taken_ns
            .is_some_and(|t| now_ns.saturating_sub(t) <= self.max_age_ns)
            .then_some(scan)
    }
}

/// The `[base]` table of `agent.toml`: the robot base a hardware driver drives. Every field
/// has a default: the limits and the mount are `model`'s (the Burger's by default) unless
/// written.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaseSettings {
    /// The TurtleBot3 model: the defaults of `lidar_mount`, `max_linear_mps` and
    /// `max_angular_radps`. Default the Burger.
    pub model: RobotModel,
    /// Where the robot's odometry frame sits in the fleet's world frame, `[x_m, y_m,
    /// theta_rad]`: the robot's pose in the world when its odometry read zero (a TurtleBot3's
    /// odometry starts at zero wherever it is switched on). Default the origin.
    pub initial_pose: [f64; 3],
    /// The LiDAR's pose in the robot frame, `[x_m, y_m, yaw_rad]`. Unset: `model`'s
    /// `base_scan` (the Burger's `[-0.032, 0.0, 0.0]`).
    pub lidar_mount: Option<[f64; 3]>,
    /// Commands are clamped to these before they go to the base. Unset: `model`'s (the
    /// Burger's 0.22 m/s and 2.84 rad/s).
    pub max_linear_mps: Option<f64>,
    pub max_angular_radps: Option<f64>,
    /// After a stop, the zero command is sent again every `stop_repeat_period_ms` for
    /// `stop_repeat_s`. Defaults 1 s and 100 ms.
    pub stop_repeat_s: f64,
    pub stop_repeat_period_ms: u64,
    /// A scan is passed on only if odometry arrived within this time, ms, so that no scan is
    /// planned from a stale pose. Default 500.
    pub max_odom_age_ms: u64,
}

impl Default for BaseSettings {
    fn default() -> Self {
        Self {
            model: RobotModel::default(),
            initial_pose: [0.0; 3],
            lidar_mount: None,
            max_linear_mps: None,
            max_angular_radps: None,
            stop_repeat_s: 1.0,
            stop_repeat_period_ms: 100,
            max_odom_age_ms: 500,
        }
    }
}

/// A refused `[base]` setting.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("base setting `{field}`: {reason}")]
pub struct BaseSettingError {
    pub field: &'static str,
    pub reason: String,
}

impl BaseSettings {
    pub fn validate(&self) -> Result<(), BaseSettingError> {
        let bad = |field, reason: String| Err(BaseSettingError { field, reason });
        let mount = self.mount().robot_from_sensor;
        for (field, v) in [
            ("initial_pose", self.initial_pose),
            ("lidar_mount", [mount.x_m, mount.y_m, mount.theta_rad]),
        ] {
            if !v.iter().all(|x| x.is_finite()) {
                return bad(field, format!("{v:?} is not three finite numbers"));
            }
        }
        let limits = self.limits();
        for (field, v) in [
            ("max_linear_mps", limits.max_linear_mps),
            ("max_angular_radps", limits.max_angular_radps),
        ] {
            if let Err(e) = proto::positive(field, v) {
                return bad(field, format!("must be a positive number, got {}", e.value));
            }
        }
        if !(self.stop_repeat_s.is_finite() && self.stop_repeat_s >= 0.0) {
            return bad(
                "stop_repeat_s",
                format!("must be 0 or more seconds, got {}", self.stop_repeat_s),
            );
        }
        for (field, v) in [
            ("stop_repeat_period_ms", self.stop_repeat_period_ms),
            ("max_odom_age_ms", self.max_odom_age_ms),
        ] {
            if v == 0 {
                return bad(field, "must be at least 1 ms".into());
            }
        }
        Ok(())
    }

    pub fn world_from_odom(&self) -> Pose2 {
        let [x, y, t] = self.initial_pose;
        Pose2::new(x, y, t)
    }

    /// The LiDAR's mount: `lidar_mount` if written, else `model`'s.
    pub fn mount(&self) -> LidarMount {
        match self.lidar_mount {
            Some([x, y, t]) => LidarMount {
                robot_from_sensor: Pose2::new(x, y, t),
            },
            None => self.model.lidar_mount(),
        }
    }

    /// The velocity limits: each one written, else `model`'s.
    pub fn limits(&self) -> VelocityLimits {
        let preset = self.model.limits();
        VelocityLimits {
            max_linear_mps: self.max_linear_mps.unwrap_or(preset.max_linear_mps),
            max_angular_radps: self.max_angular_radps.unwrap_or(preset.max_angular_radps),
        }
    }

    pub fn fresh_odometry(&self) -> FreshOdometry {
        FreshOdometry::new(
            self.world_from_odom(),
            self.max_odom_age_ms.saturating_mul(1_000_000),
        )
    }

    pub fn schedule(&self) -> CmdVelSchedule {
        CmdVelSchedule::new(
            (self.stop_repeat_s * 1e9) as u64,
            self.stop_repeat_period_ms.saturating_mul(1_000_000),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_are_clamped_to_the_burger() {
        let l = VelocityLimits::BURGER;
        assert_eq!(l.clamp(0.5, -5.0), (0.22, -2.84));
        assert_eq!(l.clamp(-0.1, 1.0), (-0.1, 1.0));
        assert_eq!(l.clamp(f64::NAN, 1.0), (0.0, 0.0));
    }

    #[test]
    fn a_stop_is_repeated_for_its_window_and_changes_go_out_at_once() {
        const MS: u64 = 1_000_000;
        let mut s = CmdVelSchedule::new(1000 * MS, 100 * MS);
        assert!(s.offer(0.1, 0.0, 0));
        assert!(
            !s.offer(0.1, 0.0, 10 * MS),
            "an unchanged motion is not repeated"
        );
        assert!(s.offer(0.12, 0.0, 20 * MS));
        assert!(s.offer(0.0, 0.0, 30 * MS), "the stop goes out at once");
        let sent: Vec<u64> = (4..200)
            .map(|i| i * 10 * MS)
            .filter(|&t| s.offer(0.0, 0.0, t))
            .collect();
        // Every 100 ms after the first stop, for one second, then silence.
        assert_eq!(sent.first(), Some(&(130 * MS)));
        assert_eq!(sent.last(), Some(&(1030 * MS)));
        assert_eq!(sent.len(), 10);
        assert!(s.offer(0.05, 0.1, 2000 * MS));
        assert!(
            s.offer(0.0, 0.0, 2010 * MS),
            "a new stop starts a new window"
        );
        assert!(s.offer(0.0, 0.0, 2110 * MS));
    }

    #[test]
    fn base_settings_name_the_bad_field() {
        assert!(BaseSettings::default().validate().is_ok());
        let s = BaseSettings {
            initial_pose: [0.0, f64::NAN, 0.0],
            ..Default::default()
        };
        assert_eq!(s.validate().expect_err("refused").field, "initial_pose");
        let s = BaseSettings {
            max_linear_mps: Some(0.0),
            ..Default::default()
        };
        assert_eq!(s.validate().expect_err("refused").field, "max_linear_mps");
        let s = BaseSettings {
            model: RobotModel::Waffle,
            lidar_mount: Some([f64::INFINITY, 0.0, 0.0]),
            ..Default::default()
        };
        assert_eq!(s.validate().expect_err("refused").field, "lidar_mount");
    }

    fn base(text: &str) -> BaseSettings {
        toml::from_str(text).expect("parses")
    }

    #[test]
    fn the_model_gives_the_limits_and_the_mount_unless_they_are_written() {
        let burger = BaseSettings::default();
        assert_eq!(burger.model, RobotModel::Burger);
        assert_eq!(burger.limits(), VelocityLimits::BURGER);
        assert_eq!(burger.limits().clamp(0.5, -5.0), (0.22, -2.84));
        assert_eq!(burger.mount(), LidarMount::default());
        for name in ["waffle", "waffle-pi"] {
            let w = base(&format!("model = \"{name}\"\n"));
            assert_eq!(w.model.to_string(), name);
            assert_eq!(w.limits().clamp(0.5, -5.0), (0.26, -1.82), "{name}");
            assert_eq!(
                w.mount().robot_from_sensor,
                Pose2::new(-0.064, 0.0, 0.0),
                "{name}"
            );
            assert!(w.validate().is_ok());
        }
        // A key written wins over the preset, and only that key.
        let w = base("model = \"waffle\"\nmax_linear_mps = 0.1\nlidar_mount = [0.0, 0.0, 1.5]\n");
        assert_eq!(w.limits().max_linear_mps, 0.1);
        assert_eq!(w.limits().max_angular_radps, 1.82);
        assert_eq!(w.mount().robot_from_sensor, Pose2::new(0.0, 0.0, 1.5));
        // The same keys under the Burger's preset.
        let b = base("max_angular_radps = 1.0\n");
        assert_eq!(
            b.limits(),
            VelocityLimits {
                max_linear_mps: 0.22,
                max_angular_radps: 1.0
            }
        );
        let e = toml::from_str::<BaseSettings>("model = \"waffle_pi\"\n").expect_err("refused");
        assert!(e.to_string().contains("waffle_pi"), "{e}");
    }

    /// The settings file and `--model` spell a model alike.
    #[test]
    fn model_names_are_the_settings_files() {
        use serde::de::value::{Error as DeError, StrDeserializer};
        use serde::de::IntoDeserializer;
        for &(model, name, _) in RobotModel::CHOICES {
            let d: StrDeserializer<'_, DeError> = name.into_deserializer();
            assert_eq!(RobotModel::deserialize(d), Ok(model), "{name}");
            assert_eq!(RobotModel::from_choice_name(name), Some(model));
        }
        assert_eq!(RobotModel::CHOICES[0].0, RobotModel::default());
    }
}
