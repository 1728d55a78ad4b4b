//! `planner-server serve`: plan for a fleet over Zenoh until Ctrl-C or SIGTERM.

use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::choice::choice;
use fleet_glue::{shutdown_signal, ZenohArgs};
use fleet_record::{RecordOptions, Sinks};
use planner_core::perception::ModelKind;
use planner_server::record::{PlanRecorder, RecordingObserver};
use planner_server::runs;
use planner_server::served_model;
use planner_server::server::PlanObserver;
use planner_server::server::{self, ServerSettings};
use std::path::PathBuf;
use std::sync::Arc;

#[derive(Args, Debug)]
pub struct ServeArgs {
    /// Planner settings (TOML, see deploy/planner.toml); flags override them.
    #[arg(long, value_name = "FILE.toml")]
    settings: Option<PathBuf>,
    /// Key prefix of the fleet [default: fleet].
    #[arg(long)]
    prefix: Option<String>,
    /// This planner's id, the segment of its status key [default: main].
    #[arg(long)]
    id: Option<String>,
    /// Obstacle model [default: ellipse-mvee].
    #[arg(long, value_parser = choice::<ModelKind>())]
    model: Option<ModelKind>,
    /// Command deadline after the scan's stamp, ms [default: 150].
    #[arg(long)]
    deadline_ms: Option<u64>,
    /// Serve with a model that does not hold every point of its cluster (`ellipse-paper`):
    /// the ends of a wall stick out of it, so its barrier does not keep robots off them.
    #[arg(long)]
    allow_uncovering_model: bool,
    /// Record every plan step to `DIR/planner-<id>-<unix seconds>.mcap` (MCAP, ROS 2 types:
    /// scans, odometry, commands, obstacle markers, the way, /tf, each step's decision), for
    /// Foxglove, `ros2 bag` or `replay`; finished cleanly on Ctrl-C or SIGTERM.
    #[arg(long, value_name = "DIR")]
    record: Option<PathBuf>,
    /// With --record: start a new file once one reaches this many MiB [default: 512].
    #[arg(long, value_name = "MIB", requires = "record", default_value_t = 512.0)]
    record_max_mib: f64,
    #[command(flatten)]
    live: super::shared::LiveArgs,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

pub fn run(args: ServeArgs) -> Result<()> {
    // -e, then FLEET_ROUTER, then --config: checked before anything else starts.
    let zenoh = args.zenoh.clone().with_environment()?;
    let mut settings: ServerSettings = fleet_glue::settings_file(args.settings.as_deref())?;
    if let Some(prefix) = args.prefix {
        settings.prefix = prefix;
    }
    if let Some(id) = args.id {
        settings.planner_id = id;
    }
    if let Some(model) = args.model {
        settings.perception.model = model;
    }
    if let Some(deadline_ms) = args.deadline_ms {
        settings.deadline_ms = deadline_ms;
    }
    settings.validate()?;
    served_model::check(settings.perception.model, args.allow_uncovering_model)?;
    let live = args
        .live
        .start(&format!("planner-server {}", settings.planner_id))?;
    let recorder = match &args.record {
        None => None,
        Some(dir) => {
            let mib = args.record_max_mib;
            anyhow::ensure!(
                mib.is_finite() && mib > 0.0,
                "--record-max-mib must be a positive number of MiB, got {mib}"
            );
            let unix_s = std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_secs());
            let name = format!("planner-{}-{unix_s}.mcap", settings.planner_id);
            let options = RecordOptions {
                max_file_bytes: Some((mib * 1024.0 * 1024.0) as u64),
            };
            Some(
                PlanRecorder::create_in(dir, &name, options)
                    .with_context(|| format!("--record {}", dir.display()))?,
            )
        }
    };
    let recorder = match (recorder, &live) {
        (Some(mut r), Some(l)) => {
            r.add_sink(Box::new(l.sink()));
            Some(r)
        }
        (None, Some(l)) => Some(PlanRecorder::new(Sinks::new(vec![Box::new(l.sink())]))),
        (r, None) => r,
    };
    let recording = recorder.map(|r| Arc::new(RecordingObserver::new(r)));
    let observer = recording.clone().map(|r| r as Arc<dyn PlanObserver>);
    runs::runtime()?.block_on(async {
        // Without --config, the planner starts from the settings for links that carry a
        // fleet (`deploy/zenoh/router.json5` sets the same).
        let session = zenoh
            .open_with(fleet_glue::flags::BUSY_LINK_DEFAULTS)
            .await?;
        server::serve(session.clone(), settings, observer, shutdown_signal()).await?;
        let _ = session.close().await;
        Ok::<_, anyhow::Error>(())
    })?;
    if let Some(recording) = recording {
        for path in recording.finish()? {
            println!("wrote {}", path.display());
        }
    }
    super::shared::print_live(live.as_ref());
    Ok(())
}
