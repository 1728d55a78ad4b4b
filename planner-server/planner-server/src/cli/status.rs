//! `planner-server status`: print the per-robot figures of every running planner.

use super::shared::positive_s;
use anyhow::Result;
use clap::Args;
use fleet_glue::ZenohArgs;
use planner_server::report;
use planner_server::runs;
use planner_server::server;
use proto::keys::Keys;

#[derive(Args, Debug)]
pub struct StatusArgs {
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// How long to wait for planners to answer, s.
    #[arg(long, default_value_t = 2.0)]
    timeout: f64,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    zenoh: ZenohArgs,
}

pub fn run(args: StatusArgs) -> Result<()> {
    let timeout = positive_s("--timeout", args.timeout)?;
    let keys = Keys::new(&args.prefix)?;
    // -e, then FLEET_ROUTER, then --config.
    let zenoh = args.zenoh.clone().with_environment()?;
    let statuses = runs::runtime()?.block_on(async {
        let session = zenoh.open().await?;
        let out = server::query_status_until_answered(&session, &keys, timeout).await;
        let _ = session.close().await;
        out
    })?;
    if args.json {
        println!("{}", report::status_json(&statuses));
    } else {
        print!("{}", report::status_table(&statuses));
    }
    if statuses.is_empty() {
        anyhow::bail!("no planner answered on {}/planner/*/status", args.prefix);
    }
    Ok(())
}
