//! `robot-agent`: a thin command line over the `robot_agent` library; each subcommand is a
//! module of [`cli`].

mod cli;

fn main() -> anyhow::Result<()> {
    cli::main()
}
