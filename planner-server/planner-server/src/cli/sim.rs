//! `planner-server sim`: run one world in closed loop and write each robot's CSV and
//! summary.json (and with `--plot`, paths.svg).

use super::shared::{
    load_settings, positive_s, print_live, print_written, LiveArgs, RecordArgs, TransportArgs,
};
use anyhow::Result;
use clap::Args;
use fleet_glue::choice::choice;
use fleet_sim::profile::{Profile, ProfileName};
use fleet_sim::world::World;
use planner_core::perception::ModelKind;
use planner_core::safety::Controller;
use planner_server::report;
use planner_server::runs;
use planner_server::sim::SimConfig;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct SimArgs {
    /// World file (TOML), or a built-in world's name (`paper`, `room`, `structured/<name>`).
    #[arg(long, value_name = "FILE.toml")]
    world: PathBuf,
    /// Obstacle model fitted to each cluster [default: the settings file's, else
    /// ellipse-mvee].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// Controller: `clearance` or `paper` (fixed speed, eq. 12, one model per cluster)
    /// [default: the settings file's, else clearance].
    #[arg(long, value_parser = choice::<Controller>())]
    controller: Option<Controller>,
    /// Planner settings (TOML, the file `serve` reads; see deploy/planner.toml): its
    /// [perception], [safety] and footprint; the flags above win over it; see below.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The real robot's timing and sensors the runs have: `ideal` (instant scans at the true
    /// pose, answers applied at once, perfect odometry) or a Burger with its LiDAR (`lds01`,
    /// `lds02`, `lds03`: scan skew, a delay up to the deadline with some answers lost and the
    /// agent's hold, acceleration limits, 2%/3% odometry drift; the judge sees the truth).
    /// [default: the world file's `profile`, else ideal]
    #[arg(long, value_parser = choice::<ProfileName>())]
    profile: Option<ProfileName>,
    /// Seed of the LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Give up on a robot after this many simulated seconds.
    #[arg(long, default_value_t = 60.0)]
    max_time: f64,
    #[command(flatten)]
    transport: TransportArgs,
    #[command(flatten)]
    record: RecordArgs,
    #[command(flatten)]
    live: LiveArgs,
    /// Also draw paths.svg in the output directory: the world, every robot's path with its
    /// start and goal, and a marker where a robot touched something.
    #[arg(long)]
    plot: bool,
}

pub fn run(args: SimArgs) -> Result<()> {
    positive_s("--max-time", args.max_time)?;
    let world = World::open(&args.world)?;
    let settings = load_settings(args.settings.as_deref())?;
    let config = SimConfig {
        seed: args.seed,
        profile: Profile::named(ProfileName::chosen(args.profile, &world)),
        max_time_s: args.max_time,
        ..runs::run_config(&settings, args.model, args.controller)
    };
    anyhow::ensure!(
        args.live.foxglove.is_none() || args.transport.realtime,
        "--foxglove needs --realtime: a lockstep run goes by faster than anyone can watch"
    );
    let live = args.live.start("planner-server sim")?;
    let observe = runs::Observe {
        record: args.record.options()?,
        live: live.as_ref().map(|l| l.sink()),
    };
    let mut written = runs::Written::default();
    let results = runs::simulate_into(
        &world,
        &config,
        &args.out,
        &args.transport.transport(),
        &observe,
        &mut written,
    )?;
    if args.plot {
        runs::plot_paths_into(&world, &config, &results, &args.out, &mut written)?;
    }
    println!("{}", report::summary_json(&world, &config, &results));
    print_written(&written);
    print_live(live.as_ref());
    Ok(())
}
