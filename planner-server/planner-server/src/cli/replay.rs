//! `planner-server replay`: re-plan a recording and say where the commands part.

use super::shared::load_settings;
use anyhow::Result;
use clap::Args;
use fleet_glue::choice::choice;
use planner_core::perception::ModelKind;
use planner_core::safety::Controller;
use planner_server::replay::{self, ReplayOverrides};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct ReplayArgs {
    /// A recording (`--record` of sim, demo, eval or serve).
    #[arg(value_name = "FILE.mcap")]
    file: PathBuf,
    /// Plan every robot with this file's settings (planner.toml) instead of the ones each
    /// robot's planner recorded.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Obstacle model to re-plan with [default: the recorded one].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// Controller to re-plan with [default: the recorded one].
    #[arg(long, value_parser = choice::<Controller>())]
    controller: Option<Controller>,
    /// Write the re-planned steps as a new recording in this folder (`replay.mcap`).
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

pub fn run(args: ReplayArgs) -> Result<()> {
    let settings = match &args.settings {
        Some(path) => {
            let s = load_settings(Some(path))?;
            Some((s.perception, s.resolved_safety()))
        }
        None => None,
    };
    let overrides = ReplayOverrides {
        settings,
        model: args.model,
        controller: args.controller,
    };
    let out = args.out.as_ref().map(|dir| dir.join("replay.mcap"));
    let robots = replay::replay(&args.file, &overrides, out.as_deref())?;
    println!("| robot | steps | commands that differ | max dv (m/s) | max domega (rad/s) | first parting (s) |");
    println!("|---|---|---|---|---|---|");
    for r in &robots {
        let parting = r
            .first_parting_s
            .map_or("-".to_owned(), |s| format!("{s:.2}"));
        println!(
            "| {} | {} | {} | {:.4} | {:.4} | {parting} |",
            r.robot, r.steps, r.differing, r.max_dv_mps, r.max_domega_radps
        );
    }
    if let Some(out) = out {
        println!("wrote {}", out.display());
    }
    Ok(())
}
