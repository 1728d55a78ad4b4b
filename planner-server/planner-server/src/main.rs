//! `planner-server`: a thin command line over the `planner_server` library. Each subcommand's
//! flags and what it does with them are in [`cli`], one file per subcommand; the rules they
//! apply are the library's.

mod cli;

use clap::Parser;

/// Parses the command line, sets up logging at its verbosity and runs the subcommand. An
/// error is printed with its causes and exits with status 1; clap's own errors exit with 2.
fn main() -> anyhow::Result<()> {
    let cli = cli::Cli::parse();
    fleet_glue::init_tracing(cli.verbose);
    cli::run(cli.command)
}
