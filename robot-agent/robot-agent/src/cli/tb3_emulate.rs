//! `robot-agent tb3-emulate`: one robot of a world file as a TurtleBot3's OpenCR board and
//! LiDAR on two pseudo-terminals, until Ctrl-C or SIGTERM, then its summary. Builds without
//! the `emulator` feature (the Pi's) keep the subcommand and refuse to run it.

use super::args::lidar_model;
use anyhow::Result;
use proto::lidar::LidarModel;
use std::path::PathBuf;

#[derive(clap::Args, Debug)]
pub struct Tb3EmulateArgs {
    /// The world file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// The robot of the world file to emulate; it starts at its start pose, its odometry at
    /// zero.
    #[arg(long)]
    robot: String,
    /// The LiDAR to emulate: `lds-01`, `lds-02` or `lds-03` (`lds01` etc. also)
    /// [default: the world's `[lidar] model`, itself lds-01 by default].
    #[arg(long, value_name = "MODEL", value_parser = lidar_model(), hide_possible_values = true)]
    pub(super) lidar_model: Option<LidarModel>,
    /// Also make DIR/opencr and DIR/lidar, symbolic links to the two devices (stable names,
    /// as udev rules give real ones).
    #[arg(long, value_name = "DIR")]
    link_dir: Option<PathBuf>,
    /// How long the emulated gyro calibration takes, ms (the firmware's is up to 5000).
    #[arg(long, default_value_t = 5000)]
    calibration_ms: u64,
    /// Seed of the simulated LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

#[cfg(not(feature = "emulator"))]
pub fn run(_: Tb3EmulateArgs) -> Result<()> {
    anyhow::bail!(
        "this robot-agent was built without the TurtleBot3 emulator (the Pi's build leaves it out): build it with `cargo build --release -p robot-agent` (the default features)"
    )
}

#[cfg(feature = "emulator")]
pub fn run(args: Tb3EmulateArgs) -> Result<()> {
    use anyhow::Context;
    use fleet_sim::world::World;

    let world = World::open(&args.world)?;
    let index = world.robot_index(&args.robot).with_context(|| {
        format!(
            "{}: no robot with id `{}`",
            args.world.display(),
            args.robot
        )
    })?;
    let start = world.robots[index].start;
    let lidar_model = args.lidar_model.unwrap_or(world.lidar.model);
    let settings = tb3_emulator::EmulatorSettings {
        lidar: lidar_model,
        seed: args.seed,
        calibration_ms: args.calibration_ms,
        ..Default::default()
    };
    let emulator = tb3_emulator::Tb3Emulator::start(world, index, settings)?;
    let (opencr, lidar) = (
        emulator.opencr_path().to_owned(),
        emulator.lidar_path().to_owned(),
    );
    let mut links = Vec::new();
    if let Some(dir) = &args.link_dir {
        std::fs::create_dir_all(dir).with_context(|| format!("--link-dir {}", dir.display()))?;
        for (name, target) in [("opencr", &opencr), ("lidar", &lidar)] {
            let link = dir.join(name);
            // A link left by an earlier run points at a terminal that is gone.
            let _ = std::fs::remove_file(&link);
            std::os::unix::fs::symlink(target, &link)
                .with_context(|| format!("linking {} to {}", link.display(), target.display()))?;
            links.push(link);
        }
    }
    let (opencr_shown, lidar_shown) = match links.as_slice() {
        [o, l] => (o.clone(), l.clone()),
        _ => (opencr.clone(), lidar.clone()),
    };
    println!(
        "{} (emulated TurtleBot3, {}): OpenCR on {}, LiDAR on {}",
        args.robot,
        lidar_model,
        opencr.display(),
        lidar.display()
    );
    println!(
        "drive it with: robot-agent run --driver tb3 --robot {} --opencr {} --lidar {} --lidar-model {} --world {} --initial-pose={},{},{}",
        args.robot,
        opencr_shown.display(),
        lidar_shown.display(),
        lidar_model,
        args.world.display(),
        start.x_m,
        start.y_m,
        start.theta_rad
    );
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    runtime.block_on(fleet_glue::shutdown_signal());
    let state = emulator.stop();
    for link in links {
        let _ = std::fs::remove_file(link);
    }
    println!(
        "{}",
        robot_agent::summary::tb3_emulator_line(&args.robot, &state)
    );
    Ok(())
}
