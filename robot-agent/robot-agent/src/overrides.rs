//! How command-line flags override `agent.toml`: every flag given replaces its key of the
//! file, every flag left out keeps the file's value (or the default, without a file); the
//! result is checked as a whole, so a flag cannot slip past a rule the file must keep.

use crate::base::RobotModel;
use crate::ros2::graph::Distro;
use crate::ros2::link::{GraphSettings, Transport};
use crate::settings::AgentFile;
use anyhow::Result;
use proto::lidar::LidarModel;
use proto::Pose2;
use std::path::Path;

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
    /// `localisation_topic` (an empty string turns it off).
    pub localisation_topic: Option<String>,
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
        if let Some(topic) = &self.localisation_topic {
            graph.localisation_topic = Some(topic.clone());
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
