//! Flags more than one subcommand takes: the hardware a driver opens, its settings file and
//! the flags over it (`run` and `scan`), where the robot's ROS 2 graph is (those and
//! `tb3-sim`), and the parser of `--lidar-model` (`run`, `scan`, `tb3-sim`, `tb3-emulate`).

use clap::builder::{PossibleValue, TypedValueParser};
use fleet_glue::choice::choice;
use fleet_glue::flags::parse_pose;
use proto::lidar::LidarModel;
use proto::Pose2;
use robot_agent::base::RobotModel;
use robot_agent::overrides::{AgentOverrides, GraphOverrides};
use robot_agent::ros2::graph::Distro;
use robot_agent::ros2::link::{RosFrame, Transport};
use std::ffi::OsStr;
use std::path::{Path, PathBuf};

/// What the ros2 and tb3 drivers open, for `run` and `scan`: the settings file and the flags
/// that override its `[base]`, `[ros2]` and `[tb3]` tables.
#[derive(clap::Args, Debug, Default)]
pub struct DriverArgs {
    /// Agent settings (TOML, see deploy/agent.toml); flags override them.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// ros2 and tb3 drivers: the TurtleBot3 model, `burger`, `waffle` or `waffle-pi`: the
    /// defaults of the velocity limits and the LiDAR mount ([base] keys written win)
    /// [default: burger].
    #[arg(long, value_name = "MODEL", value_parser = choice::<RobotModel>(), hide_possible_values = true)]
    model: Option<RobotModel>,
    /// ros2 and tb3 drivers: where the robot's odometry frame sits in the fleet's world frame, i.e.
    /// the robot's world pose when its odometry read zero, `X,Y,THETA` (m, m, rad)
    /// [default: 0,0,0].
    #[arg(long, value_name = "X,Y,THETA", value_parser = parse_pose, allow_hyphen_values = true)]
    initial_pose: Option<Pose2>,
    /// ros2 and tb3 drivers: the LiDAR's pose on the robot, `X,Y,YAW` (m, m, rad) [default: the
    /// model's base_scan: the Burger's -0.032,0,0, the Waffles' -0.064,0,0].
    #[arg(long, value_name = "X,Y,YAW", value_parser = parse_pose, allow_hyphen_values = true)]
    lidar_mount: Option<Pose2>,
    #[command(flatten)]
    ros: RosArgs,
    #[command(flatten)]
    tb3: Tb3Args,
}

impl DriverArgs {
    /// `--settings`.
    pub fn settings(&self) -> Option<&Path> {
        self.settings.as_deref()
    }

    /// The flags given, as overrides of `agent.toml` (none of its top-level keys).
    pub fn overrides(&self) -> AgentOverrides {
        AgentOverrides {
            prefix: None,
            hold_ms: None,
            mode: None,
            nominal_timeout_ms: None,
            model: self.model,
            initial_pose: self.initial_pose,
            lidar_mount: self.lidar_mount,
            ros2: self.ros.overrides(),
            opencr: self.tb3.opencr.clone(),
            lidar: self.tb3.lidar.clone(),
            lidar_model: self.tb3.lidar_model,
        }
    }
}

/// Where a bare TurtleBot3's devices are; each flag overrides the `[tb3]` table of --settings.
#[derive(clap::Args, Debug, Default)]
pub struct Tb3Args {
    /// tb3 driver: the OpenCR board's serial device [default: /dev/ttyACM0].
    #[arg(long, value_name = "PATH")]
    opencr: Option<String>,
    /// tb3 driver: the LiDAR's serial device [default: /dev/ttyUSB0].
    #[arg(long, value_name = "PATH")]
    lidar: Option<String>,
    /// The robot's LiDAR: `lds-01`, `lds-02` or `lds-03` (`lds01` etc. also). Every scan then
    /// goes to the planner with the model's rated range window (LDS-01 0.12-3.5 m, LDS-02
    /// 0.16-8.0 m, LDS-03 0.05-12 m), returns outside it dropped as no returns, rather than
    /// the window the vendor's driver writes (LDS-02 0.0-100.0, which hides its 0.16 m blind
    /// zone). tb3 driver: also the serial protocol to decode [default: lds-01]. ros2 driver:
    /// optional; without it scans keep the window their ROS driver wrote [default: none].
    #[arg(long, value_name = "MODEL", value_parser = lidar_model(), hide_possible_values = true)]
    lidar_model: Option<LidarModel>,
}

/// Where the robot's ROS 2 graph is; each flag overrides the `[ros2]` table of --settings.
#[derive(clap::Args, Debug, Default)]
pub struct RosArgs {
    /// ROS 2 distro on the robot: `jazzy` (cmd_vel is TwistStamped) or `humble` (Twist)
    /// [default: jazzy].
    #[arg(
        long,
        value_name = "DISTRO",
        value_parser = choice::<Distro>(),
        hide_possible_values = true
    )]
    ros_distro: Option<Distro>,
    /// `rmw-zenoh` (the robot runs rmw_zenoh_cpp and rmw_zenohd) or `bridge` (the robot runs
    /// zenoh-bridge-ros2dds) [default: rmw-zenoh].
    #[arg(
        long,
        value_name = "TRANSPORT",
        value_parser = choice::<Transport>(),
        hide_possible_values = true
    )]
    ros_transport: Option<Transport>,
    /// The robot's ROS 2 domain [default: the ROS_DOMAIN_ID variable, else [ros2] domain of
    /// --settings, else 0].
    #[arg(long, value_name = "N")]
    ros_domain: Option<u32>,
    /// The robot's ROS namespace, e.g. /tb3_1 [default: none].
    #[arg(long, value_name = "NS")]
    ros_namespace: Option<String>,
    /// The robot's Zenoh router [default: tcp/127.0.0.1:7447].
    #[arg(long, value_name = "ENDPOINT")]
    ros_connect: Option<String>,
    /// Topic names, relative to the namespace [defaults: scan, odom, cmd_vel].
    #[arg(long, value_name = "TOPIC")]
    ros_scan_topic: Option<String>,
    #[arg(long, value_name = "TOPIC")]
    ros_odom_topic: Option<String>,
    #[arg(long, value_name = "TOPIC")]
    ros_cmd_vel_topic: Option<String>,
    /// With --mode filter: the topic of nominal commands (remap Nav2's controller or teleop
    /// here), of cmd_vel's type unless --ros-cmd-in-type says otherwise [default: cmd_vel_in].
    #[arg(long, value_name = "TOPIC")]
    ros_cmd_in: Option<String>,
    /// The type of --ros-cmd-in: `twist` (geometry_msgs/msg/Twist) or `twist-stamped`
    /// [default: cmd_vel's: TwistStamped on Jazzy, Twist on Humble].
    #[arg(long, value_name = "TYPE", value_parser = ["twist", "twist-stamped"])]
    ros_cmd_in_type: Option<String>,
    /// The robot's localisation (geometry_msgs/msg/PoseWithCovarianceStamped in the map
    /// frame, e.g. Nav2 AMCL's amcl_pose), relative to the namespace: the pose reported is
    /// then the map's, and every robot of the fleet must localise in the same map
    /// [default: none; "" turns the file's off].
    #[arg(long, value_name = "TOPIC")]
    ros_localisation_topic: Option<String>,
    /// The frame the fleet sees the robot in: `auto` (the map's once /tf carries map->odom,
    /// odometry placed by the initial pose until then), `map` (the robot waits for map->odom)
    /// or `odom` (odometry placed by the initial pose) [default: auto].
    #[arg(
        long,
        value_name = "FRAME",
        value_parser = choice::<RosFrame>(),
        hide_possible_values = true
    )]
    ros_frame: Option<RosFrame>,
}

impl RosArgs {
    /// The flags given, as overrides of the `[ros2]` table.
    pub fn overrides(&self) -> GraphOverrides {
        GraphOverrides {
            distro: self.ros_distro,
            transport: self.ros_transport,
            domain: self.ros_domain,
            namespace: self.ros_namespace.clone(),
            connect: self.ros_connect.clone(),
            scan_topic: self.ros_scan_topic.clone(),
            odom_topic: self.ros_odom_topic.clone(),
            cmd_vel_topic: self.ros_cmd_vel_topic.clone(),
            cmd_in_topic: self.ros_cmd_in.clone(),
            stamped_cmd_in: self
                .ros_cmd_in_type
                .as_deref()
                .map(|t| t == "twist-stamped"),
            localisation_topic: self.ros_localisation_topic.clone(),
            frame: self.ros_frame,
        }
    }
}

/// The parser of `--lidar-model`: [`LidarModel`]'s choice table, reached from every spelling
/// its `FromStr` reads (`lds01`, `LDS-02`, `lds_03`), which the table's exact names alone would
/// refuse. Used with `hide_possible_values`, as each flag's help lists the models itself.
pub fn lidar_model() -> impl TypedValueParser<Value = LidarModel> {
    AnySpelling(choice::<LidarModel>())
}

/// A parser of [`LidarModel`] names, given the model's canonical name for any spelling.
#[derive(Clone)]
struct AnySpelling<P>(P);

impl<P: TypedValueParser<Value = LidarModel>> TypedValueParser for AnySpelling<P> {
    type Value = LidarModel;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &OsStr,
    ) -> Result<LidarModel, clap::Error> {
        let canonical = value
            .to_str()
            .and_then(|s| s.parse::<LidarModel>().ok())
            .map(LidarModel::name);
        self.0
            .parse_ref(cmd, arg, canonical.map_or(value, OsStr::new))
    }

    fn possible_values(&self) -> Option<Box<dyn Iterator<Item = PossibleValue> + '_>> {
        self.0.possible_values()
    }
}
