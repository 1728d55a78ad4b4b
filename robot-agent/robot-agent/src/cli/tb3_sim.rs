//! `robot-agent tb3-sim`: one robot of a world file as a TurtleBot3 on ROS 2 over Zenoh, until
//! Ctrl-C or SIGTERM, then its summary.

use super::args::{lidar_model, RosArgs};
use anyhow::{Context, Result};
use fleet_glue::{Mode, ZenohArgs};
use fleet_sim::world::World;
use proto::clock::MonotonicClock;
use proto::lidar::LidarModel;
use proto::RobotId;
use robot_agent::agent::SimDriver;
use robot_agent::drivers::robot_router_session;
use robot_agent::overrides;
use robot_agent::ros2::tb3_sim::{run_tb3_sim, Tb3SimSettings, Tb3SimStats};
use robot_agent::summary;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

#[derive(clap::Args, Debug)]
pub struct Tb3SimArgs {
    /// The world file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// The robot of the world file to simulate; it starts at its start pose, its odometry at
    /// zero.
    #[arg(long)]
    robot: String,
    /// Whose driver's scans to publish: `lds-01` (0.0 for no echo, the world's range
    /// window), `lds-02` (a varying beam count, NaN for no echo, range_min 0.0 and range_max
    /// 100.0 as ld08_driver writes them) or `lds-03` (NaN for no echo, 0.10 and 100.0 as
    /// coin_d4_driver writes them) [default: the world's `[lidar] model`, itself lds-01 by
    /// default].
    #[arg(long, value_name = "MODEL", value_parser = lidar_model(), hide_possible_values = true)]
    lidar_model: Option<LidarModel>,
    /// Be the robot's Zenoh router, listening here (standing in for rmw_zenohd or the
    /// bridge), e.g. tcp/127.0.0.1:7447. Without it, connect to --ros-connect as a client.
    #[arg(long, value_name = "ENDPOINT")]
    ros_listen: Option<String>,
    /// Agent settings (TOML): its `[ros2]` table is read; flags override it.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Seed of the simulated LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    #[command(flatten)]
    ros: RosArgs,
}

pub fn run(args: Tb3SimArgs) -> Result<()> {
    // The simulated robot's ROS domain as the agent reads it: --ros-domain, ROS_DOMAIN_ID, file.
    let environment = overrides::AgentEnvironment::from_process()?;
    let graph = overrides::tb3_sim_graph(
        args.settings.as_deref(),
        &environment.under_graph(args.ros.overrides()),
        args.ros_listen.as_deref(),
    )?;
    let robot =
        RobotId::new(args.robot.clone()).with_context(|| format!("--robot `{}`", args.robot))?;
    let world = World::open(&args.world)?;
    let sim = SimDriver::alone(&world, &robot, args.seed, 0.01)
        .with_context(|| format!("{}: no robot with id `{robot}`", args.world.display()))?;
    let settings = Tb3SimSettings {
        lidar: args.lidar_model.unwrap_or(world.lidar.model),
        ..Default::default()
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async {
        let session = match &args.ros_listen {
            Some(listen) => ZenohArgs::loopback(Mode::Router, &[], std::slice::from_ref(listen))
                .open()
                .await
                .with_context(|| format!("listening on {listen} (--ros-listen)"))?,
            None => robot_router_session(&graph).await?,
        };
        let stats = Arc::new(Mutex::new(Tb3SimStats::default()));
        let report = run_tb3_sim(
            &session,
            &graph,
            sim,
            &settings,
            Arc::new(MonotonicClock::starting_now()),
            stats,
            fleet_glue::shutdown_signal(),
        )
        .await?;
        for line in summary::tb3_sim_lines(&robot, &report) {
            println!("{line}");
        }
        let _ = session.close().await;
        Ok(())
    })
}
