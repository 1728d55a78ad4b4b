//! `planner-server study`: studies of the paper's results; `study table2`, when the paper's
//! ellipse path is shorter than its circle's.

use super::shared::print_written;
use anyhow::Result;
use clap::{Args, Subcommand};
use fleet_sim::world::World;
use planner_server::runs;
use planner_server::server::ServerSettings;
use planner_server::study::{self, StudyOptions};
use std::path::PathBuf;
use std::time::Instant;

#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(subcommand)]
    study: Study,
}

#[derive(Subcommand, Debug)]
enum Study {
    /// The paper's Table 2 explained: when its ellipse's path is shorter than its circle's.
    ///
    /// Runs the paper's scene under the paper's controller
    /// with the circle baseline (circle-centroid), the paper's ellipse (eq. 7) and the
    /// minimum-area ellipse while moving, one at a time, every setting the paper leaves open
    /// or states loosely (c1, c2, the heading gain, d_safe's margin, DBSCAN's eps and
    /// min_points, the speed, the start heading, the LiDAR's beams and noise, the control
    /// period, the goal tolerance), then a grid over the two that move the result most, and
    /// the scene with one obstacle at a time. Writes DIR/table2.csv (a row per run),
    /// DIR/table2.md (where the ellipse's path is shorter, and what each obstacle's model
    /// costs) and DIR/table2.svg (the figure), and prints a summary. In process, lockstep,
    /// deterministic; about a minute on two cores.
    Table2(Table2Args),
}

#[derive(Args, Debug)]
struct Table2Args {
    /// World file (TOML) or built-in world name: the scene studied.
    #[arg(long, value_name = "FILE.toml", default_value = "paper")]
    world: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "study-out")]
    out: PathBuf,
    /// Two values per setting, a 2x2 grid, one seed: a check that it runs.
    #[arg(long)]
    quick: bool,
    /// LiDAR noise seeds per setting [default: 10, or 1 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    seeds: Option<u64>,
}

pub fn run(args: StudyArgs) -> Result<()> {
    match args.study {
        Study::Table2(args) => table2(args),
    }
}

fn table2(args: Table2Args) -> Result<()> {
    let world = World::open(&args.world)?;
    // The demo's settings: the centre every knob moves from.
    let base = runs::run_config(&ServerSettings::default(), None, None);
    let mut options = StudyOptions::new(args.quick);
    if let Some(seeds) = args.seeds {
        options.seeds = seeds;
    }
    let started = Instant::now();
    let (study, written) = study::table2_into(&world, &base, &options, &args.out, &|line| {
        eprintln!("{line}")
    })?;
    eprintln!(
        "study: {} runs in {:.1} s on {} threads",
        study.runs.len(),
        started.elapsed().as_secs_f64(),
        options.threads
    );
    print!("{}", study::summary(&study));
    print_written(&written);
    Ok(())
}
