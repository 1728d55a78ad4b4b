//! How command-line flags and the environment override `agent.toml`: every flag given replaces
//! its key of the file, a variable ([`AgentEnvironment`]) fills a key whose flag was left out,
//! and every key with neither keeps the file's value (or the default, without a file): flag,
//! then environment, then file, then default. The result is checked as a whole, so neither can
//! slip past a rule the file must keep.

use crate::agent::AgentMode;
use crate::base::RobotModel;
use crate::ros2::graph::Distro;
use crate::ros2::link::{GraphSettings, RosFrame, Transport};
use crate::settings::AgentFile;
use anyhow::Result;
use fleet_glue::env::{self, EnvError};
use proto::lidar::LidarModel;
use proto::Pose2;
use std::ffi::OsStr;
use std::path::Path;

/// The robot's ROS 2 domain, as every ROS 2 process on the robot reads it: `[ros2] domain`
/// when `--ros-domain` is not given.
pub const ROS_DOMAIN_ID: &str = "ROS_DOMAIN_ID";

/// The variables the agent reads, parsed. Each fills its key where the flag was not given,
/// over the settings file.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct AgentEnvironment {
    /// `ROS_DOMAIN_ID`, for `[ros2] domain`.
    pub ros_domain_id: Option<u32>,
}

impl AgentEnvironment {
    /// The variables from their values (`None`: unset). Unset, empty or blank is unset, as
    /// ROS 2 reads `ROS_DOMAIN_ID`; anything but a whole number is refused.
    pub fn parse(ros_domain_id: Option<&OsStr>) -> Result<Self, EnvError> {
        let ros_domain_id = match env::text(ROS_DOMAIN_ID, ros_domain_id)? {
            None => None,
            Some(text) => Some(text.parse::<u32>().map_err(|e| EnvError {
                name: ROS_DOMAIN_ID,
                value: text.to_string(),
                reason: format!(
                    "is not a ROS domain id ({e}): a whole number, the robot's ROS_DOMAIN_ID (0 by default)"
                ),
            })?),
        };
        Ok(Self { ros_domain_id })
    }

    /// The variables of this process.
    pub fn from_process() -> Result<Self, EnvError> {
        Self::parse(env::var(ROS_DOMAIN_ID).as_deref())
    }

    /// `flags` with the keys they leave out filled from these variables.
    pub fn under_graph(&self, mut flags: GraphOverrides) -> GraphOverrides {
        flags.domain = flags.domain.or(self.ros_domain_id);
        flags
    }

    /// [`AgentEnvironment::under_graph`] for the whole file's flags.
    pub fn under(&self, mut flags: AgentOverrides) -> AgentOverrides {
        flags.ros2 = self.under_graph(flags.ros2);
        flags
    }
}

/// Flags over the `[ros2]` table: each `Some` replaces its key.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct GraphOverrides {
    pub distro: Option<Distro>,
    pub transport: Option<Transport>,
    pub domain: Option<u32>,
    pub namespace: Option<String>,
    pub connect: Option<String>,
    pub scan_topic: Option<String>,
    pub odom_topic: Option<String>,
    pub cmd_vel_topic: Option<String>,
    pub cmd_in_topic: Option<String>,
    /// `stamped_cmd_in`.
    pub stamped_cmd_in: Option<bool>,
    /// `localisation_topic` (an empty string turns it off).
    pub localisation_topic: Option<String>,
    pub frame: Option<RosFrame>,
}

impl GraphOverrides {
    /// `graph` with these overrides applied.
    pub fn apply(&self, mut graph: GraphSettings) -> GraphSettings {
        if let Some(d) = self.distro {
            graph.distro = d;
        }
        if let Some(t) = self.transport {
            graph.transport = t;
        }
        if let Some(d) = self.domain {
            graph.domain = d;
        }
        let set = |field: &mut String, flag: &Option<String>| {
            if let Some(v) = flag {
                field.clone_from(v);
            }
        };
        set(&mut graph.namespace, &self.namespace);
        set(&mut graph.connect, &self.connect);
        set(&mut graph.scan_topic, &self.scan_topic);
        set(&mut graph.odom_topic, &self.odom_topic);
        set(&mut graph.cmd_vel_topic, &self.cmd_vel_topic);
        set(&mut graph.cmd_in_topic, &self.cmd_in_topic);
        if let Some(stamped) = self.stamped_cmd_in {
            graph.stamped_cmd_in = Some(stamped);
        }
        if let Some(topic) = &self.localisation_topic {
            graph.localisation_topic = Some(topic.clone());
        }
        if let Some(frame) = self.frame {
            graph.frame = frame;
        }
        graph
    }
}

/// `run`'s flags over the whole of `agent.toml`: each `Some` replaces its key.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AgentOverrides {
    /// The fleet's key prefix (top level `prefix`).
    pub prefix: Option<String>,
    /// The command hold, ms (top level `hold_ms`).
    pub hold_ms: Option<u64>,
    /// Goal or filter mode (top level `mode`).
    pub mode: Option<AgentMode>,
    /// Filter mode's nominal timeout, ms (top level `nominal_timeout_ms`).
    pub nominal_timeout_ms: Option<u64>,
    /// `[base] model`.
    pub model: Option<RobotModel>,
    /// `[base] initial_pose`.
    pub initial_pose: Option<Pose2>,
    /// `[base] lidar_mount`.
    pub lidar_mount: Option<Pose2>,
    /// The `[ros2]` table.
    pub ros2: GraphOverrides,
    /// `[tb3] opencr`.
    pub opencr: Option<String>,
    /// `[tb3] lidar`.
    pub lidar: Option<String>,
    /// The robot's LiDAR: both `[tb3] lidar_model` and `[ros2] lidar_model`, so that whichever
    /// driver runs knows it.
    pub lidar_model: Option<LidarModel>,
}

impl AgentOverrides {
    /// `file` with these overrides applied (not yet checked).
    pub fn apply(&self, mut file: AgentFile) -> AgentFile {
        if let Some(prefix) = &self.prefix {
            file.agent.prefix.clone_from(prefix);
        }
        if let Some(hold_ms) = self.hold_ms {
            file.agent.hold_ms = hold_ms;
        }
        if let Some(mode) = self.mode {
            file.agent.mode = mode;
        }
        if let Some(ms) = self.nominal_timeout_ms {
            file.agent.nominal_timeout_ms = ms;
        }
        if let Some(model) = self.model {
            file.base.model = model;
        }
        let triple = |p: &Pose2| [p.x_m, p.y_m, p.theta_rad];
        if let Some(p) = &self.initial_pose {
            file.base.initial_pose = triple(p);
        }
        if let Some(p) = &self.lidar_mount {
            file.base.lidar_mount = Some(triple(p));
        }
        file.ros2 = self.ros2.apply(file.ros2);
        if let Some(p) = &self.opencr {
            file.tb3.opencr.clone_from(p);
        }
        if let Some(p) = &self.lidar {
            file.tb3.lidar.clone_from(p);
        }
        if let Some(m) = self.lidar_model {
            file.tb3.lidar_model = m;
            file.ros2.lidar_model = Some(m);
        }
        file
    }
}

/// The agent's settings: the file at `path` (or the defaults), then `overrides`, then every
/// rule of [`AgentFile::validate`].
pub fn agent_file(path: Option<&Path>, overrides: &AgentOverrides) -> Result<AgentFile> {
    let file: AgentFile = fleet_glue::settings_file(path)?;
    let file = overrides.apply(file);
    file.validate()?;
    Ok(file)
}

/// The robot's graph for `tb3-sim`: the `[ros2]` table of the file at `path` (or the
/// defaults), then `overrides`; a router listening at `listen` stands where the file's
/// router would be, so `connect` becomes it. Checked before it is returned.
pub fn tb3_sim_graph(
    path: Option<&Path>,
    overrides: &GraphOverrides,
    listen: Option<&str>,
) -> Result<GraphSettings> {
    let file: AgentFile = fleet_glue::settings_file(path)?;
    let mut graph = overrides.apply(file.ros2);
    if let Some(listen) = listen {
        graph.connect = listen.to_owned();
    }
    graph.validate()?;
    Ok(graph)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file(text: &str) -> tempfile::NamedTempFile {
        let file = tempfile::Builder::new()
            .suffix(".toml")
            .tempfile()
            .expect("temp file");
        std::fs::write(file.path(), text).expect("written");
        file
    }

    const FILE: &str = "prefix = \"lab\"\nhold_ms = 250\n\
        [base]\ninitial_pose = [1.0, 2.0, 0.5]\n\
        [ros2]\ndistro = \"humble\"\ntransport = \"bridge\"\ndomain = 3\nnamespace = \"/tb3_1\"\n\
        [tb3]\nopencr = \"/dev/ttyACM1\"\nlidar_model = \"lds-02\"\n";

    #[test]
    fn without_flags_the_file_decides() {
        let f = file(FILE);
        let s = agent_file(Some(f.path()), &AgentOverrides::default()).expect("valid");
        assert_eq!(s.agent.prefix, "lab");
        assert_eq!(s.agent.hold_ms, 250);
        assert_eq!(s.base.initial_pose, [1.0, 2.0, 0.5]);
        assert_eq!(s.ros2.distro, Distro::Humble);
        assert_eq!(s.ros2.transport, Transport::Bridge);
        assert_eq!((s.ros2.domain, s.ros2.namespace.as_str()), (3, "/tb3_1"));
        assert_eq!(s.tb3.opencr, "/dev/ttyACM1");
        assert_eq!(s.tb3.lidar_model, LidarModel::Lds02);
        assert_eq!(s.ros2.lidar_model, None);
        // Without a file, the defaults.
        let d = agent_file(None, &AgentOverrides::default()).expect("defaults");
        assert_eq!(d, AgentFile::default());
    }

    #[test]
    fn a_flag_overrides_the_files_value_and_only_its_own() {
        let f = file(FILE);
        let overrides = AgentOverrides {
            hold_ms: Some(400),
            initial_pose: Some(Pose2::new(-1.0, 0.0, 3.0)),
            ros2: GraphOverrides {
                distro: Some(Distro::Jazzy),
                scan_topic: Some("scan_raw".into()),
                localisation_topic: Some("amcl_pose".into()),
                ..Default::default()
            },
            lidar: Some("/dev/lidar".into()),
            lidar_model: Some(LidarModel::Lds03),
            ..Default::default()
        };
        let s = agent_file(Some(f.path()), &overrides).expect("valid");
        assert_eq!(s.agent.hold_ms, 400);
        assert_eq!(s.agent.prefix, "lab", "not overridden");
        assert_eq!(s.base.initial_pose, [-1.0, 0.0, 3.0]);
        assert_eq!(s.ros2.distro, Distro::Jazzy);
        assert_eq!(s.ros2.scan_topic, "scan_raw");
        assert_eq!(s.ros2.localisation_topic(), Some("amcl_pose"));
        assert_eq!(s.ros2.transport, Transport::Bridge, "not overridden");
        assert_eq!(s.ros2.namespace, "/tb3_1", "not overridden");
        assert_eq!(s.tb3.lidar, "/dev/lidar");
        assert_eq!(s.tb3.opencr, "/dev/ttyACM1", "not overridden");
        // One LiDAR for whichever driver runs.
        assert_eq!(s.tb3.lidar_model, LidarModel::Lds03);
        assert_eq!(s.ros2.lidar_model, Some(LidarModel::Lds03));
    }

    #[test]
    fn model_sets_the_presets_and_written_keys_win() {
        use crate::base::{RobotModel, VelocityLimits};
        let waffle = AgentOverrides {
            model: Some(RobotModel::WafflePi),
            ..Default::default()
        };
        let s = agent_file(None, &waffle).expect("valid");
        assert_eq!(s.base.limits(), VelocityLimits::WAFFLE);
        assert_eq!(
            s.base.mount().robot_from_sensor,
            Pose2::new(-0.064, 0.0, 0.0)
        );
        // The file's own limit stays; --lidar-mount replaces the preset's mount.
        let f = file("[base]\nmodel = \"burger\"\nmax_linear_mps = 0.15\n");
        let flags = AgentOverrides {
            lidar_mount: Some(Pose2::new(0.01, 0.0, 0.0)),
            ..waffle
        };
        let s = agent_file(Some(f.path()), &flags).expect("valid");
        assert_eq!(s.base.model, RobotModel::WafflePi);
        assert_eq!(s.base.limits().max_linear_mps, 0.15);
        assert_eq!(s.base.limits().max_angular_radps, 1.82);
        assert_eq!(s.base.mount().robot_from_sensor, Pose2::new(0.01, 0.0, 0.0));
    }

    #[test]
    fn ros_domain_id_comes_after_the_flag_and_before_the_file() {
        let os = |s: &'static str| Some(OsStr::new(s));
        let env = AgentEnvironment::parse(os("30")).expect("valid");
        assert_eq!(env.ros_domain_id, Some(30));
        // FILE writes domain = 3: the variable wins over it...
        let f = file(FILE);
        let s = agent_file(Some(f.path()), &env.under(AgentOverrides::default())).expect("valid");
        assert_eq!(s.ros2.domain, 30);
        // ...and --ros-domain over the variable.
        let flag = AgentOverrides {
            ros2: GraphOverrides {
                domain: Some(7),
                ..Default::default()
            },
            ..Default::default()
        };
        let s = agent_file(Some(f.path()), &env.under(flag)).expect("valid");
        assert_eq!(s.ros2.domain, 7);
        // Unset, empty or blank: the file's.
        for value in [None, os(""), os(" ")] {
            let env = AgentEnvironment::parse(value).expect("unset");
            assert_eq!(env, AgentEnvironment::default());
            let s =
                agent_file(Some(f.path()), &env.under(AgentOverrides::default())).expect("valid");
            assert_eq!(s.ros2.domain, 3, "{value:?}");
        }
        // tb3-sim's graph takes it the same way.
        let g =
            tb3_sim_graph(None, &env.under_graph(GraphOverrides::default()), None).expect("valid");
        assert_eq!(g.domain, 30);
    }

    #[test]
    fn a_bad_ros_domain_id_is_refused_naming_it() {
        for value in ["thirty", "-1", "1.5", "99999999999"] {
            let e = AgentEnvironment::parse(Some(OsStr::new(value))).expect_err(value);
            let text = e.to_string();
            assert!(
                text.starts_with(&format!("environment variable ROS_DOMAIN_ID=\"{value}\"")),
                "{text}"
            );
            assert!(text.contains("not a ROS domain id"), "{text}");
        }
    }

    #[test]
    fn the_result_is_checked_after_the_flags() {
        let f = file(FILE);
        let zero_hold = AgentOverrides {
            hold_ms: Some(0),
            ..Default::default()
        };
        let err = agent_file(Some(f.path()), &zero_hold).expect_err("refused");
        assert!(err.to_string().contains("hold_ms"), "{err}");
        let bad_namespace = AgentOverrides {
            ros2: GraphOverrides {
                namespace: Some("/tb3 1".into()),
                ..Default::default()
            },
            ..Default::default()
        };
        let err = agent_file(None, &bad_namespace).expect_err("refused");
        assert!(err.to_string().contains("tb3 1"), "{err}");
        let missing =
            agent_file(Some(Path::new("no/such/agent.toml")), &zero_hold).expect_err("no file");
        assert!(
            format!("{err:#}", err = missing).contains("no/such/agent.toml"),
            "{missing:#}"
        );
    }

    #[test]
    fn tb3_sim_listens_where_the_file_would_connect() {
        let f = file("[ros2]\nconnect = \"tcp/10.0.0.2:7447\"\ndistro = \"humble\"\n");
        let g = tb3_sim_graph(Some(f.path()), &GraphOverrides::default(), None).expect("valid");
        assert_eq!(g.connect, "tcp/10.0.0.2:7447");
        assert_eq!(g.distro, Distro::Humble);
        let flags = GraphOverrides {
            connect: Some("tcp/127.0.0.1:7000".into()),
            domain: Some(9),
            ..Default::default()
        };
        let g = tb3_sim_graph(Some(f.path()), &flags, None).expect("valid");
        assert_eq!((g.connect.as_str(), g.domain), ("tcp/127.0.0.1:7000", 9));
        let g = tb3_sim_graph(Some(f.path()), &flags, Some("tcp/127.0.0.1:7448")).expect("valid");
        assert_eq!(g.connect, "tcp/127.0.0.1:7448", "--ros-listen wins");
    }
}
