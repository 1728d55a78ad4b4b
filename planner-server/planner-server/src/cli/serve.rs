//! `planner-server serve`: plan for a fleet over Zenoh until Ctrl-C or SIGTERM.

use anyhow::Result;
use clap::Args;
use fleet_glue::choice::choice;
use fleet_glue::{shutdown_signal, ZenohArgs};
use planner_core::perception::ModelKind;
use planner_server::runs;
use planner_server::served_model;
use planner_server::server::{self, ServerSettings};
use std::path::PathBuf;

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
    #[command(flatten)]
    zenoh: ZenohArgs,
}

pub fn run(args: ServeArgs) -> Result<()> {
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
    runs::runtime()?.block_on(async {
        // Without --config, the planner starts from the settings for links that carry a
        // fleet (`deploy/zenoh/router.json5` sets the same).
        let session = args
            .zenoh
            .open_with(fleet_glue::flags::BUSY_LINK_DEFAULTS)
            .await?;
        server::serve(session.clone(), settings, None, shutdown_signal()).await?;
        let _ = session.close().await;
        Ok(())
    })
}
