//! `planner-server demo`: the paper's experiment, its tables and figures.

use super::shared::{load_settings, print_written, RecordArgs, TransportArgs};
use anyhow::Result;
use clap::Args;
use fleet_sim::world::World;
use planner_server::runs;
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct DemoArgs {
    /// World file (TOML), or the name of a built-in world (`paper`, `room`,
    /// `structured/<name>`).
    #[arg(long, value_name = "FILE.toml", default_value = "paper")]
    world: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "demo-out")]
    out: PathBuf,
    /// Seed of the LiDAR noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Planner settings (TOML, the file `serve` reads): every run plans with its
    /// [perception], [safety] and footprint, the paper's runs under the paper's controller and
    /// models, the last run (out/default/) with the file's own model and controller; see below.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    #[command(flatten)]
    transport: TransportArgs,
    #[command(flatten)]
    record: RecordArgs,
}

pub fn run(args: DemoArgs) -> Result<()> {
    let world = World::open(&args.world)?;
    let settings = load_settings(args.settings.as_deref())?;
    let base = runs::run_config(&settings, None, None);
    let demo = runs::demo(
        &world,
        &base,
        args.seed,
        &args.out,
        &args.transport.transport(),
        args.record.options()?,
    )?;
    print!("{}", demo.markdown);
    print_written(&demo.written);
    Ok(())
}
