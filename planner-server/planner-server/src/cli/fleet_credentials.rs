//! `planner-server fleet-credentials`: generate a fleet's access control, users, passwords
//! and, with --tls, certificates; or rotate one robot's.

use anyhow::{Context, Result};
use clap::Args;
use fleet_glue::Link;
use planner_server::credentials::{self as creds, FleetSpec};
use proto::keys::Keys;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct CredentialsArgs {
    /// The robots' ids, comma-separated: each gets a user, a password and, with --tls, a
    /// certificate, and may use only its own keys.
    #[arg(long, value_delimiter = ',', required_unless_present = "rotate")]
    robots: Vec<String>,
    /// Output folder (made, mode 0700, if missing).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// The router's listen endpoint [default: port 7447 on every interface, on the link of the
    /// first --connect, or else tcp/ (quic/ with --tls)]. With --tls, quic/ (TLS 1.3 over UDP)
    /// or tls/ (over TCP; zenoh 1.10's tls/ link can drop or crash under traffic both ways,
    /// eclipse-zenoh/zenoh#2557).
    #[arg(long, value_name = "ENDPOINT")]
    listen: Option<String>,
    /// The endpoint clients dial, e.g. quic/192.168.1.10:7447 (repeatable) [default: --listen,
    /// unless the router listens on every interface].
    #[arg(long, value_name = "ENDPOINT")]
    connect: Vec<String>,
    /// Encrypt every link with TLS (over QUIC unless the endpoints say tls/), and have the
    /// router and every client prove who they are with a certificate of the fleet's own CA
    /// (mutual TLS).
    #[arg(long)]
    tls: bool,
    /// Key prefix of the fleet.
    #[arg(long, default_value = "fleet")]
    prefix: String,
    /// Where router-users.txt will be on the router's host [default: DIR, made absolute].
    #[arg(long, value_name = "DIR")]
    router_dir: Option<PathBuf>,
    /// Days the certificates are valid.
    #[arg(long, default_value_t = 825)]
    valid_days: u32,
    /// Overwrite the files of an earlier run (every machine then needs its new file).
    #[arg(long)]
    force: bool,
    /// Give ROBOT of the fleet in DIR a new password (and certificate): rewrites only
    /// router-users.txt and robot-ROBOT.json5, keeping that file's endpoints and TLS;
    /// restart the router to load the new dictionary.
    #[arg(long, value_name = "ROBOT")]
    rotate: Option<String>,
}

pub fn run(args: CredentialsArgs) -> Result<()> {
    if let Some(robot) = &args.rotate {
        let robot = &creds::parse_robots(std::slice::from_ref(robot))?[0];
        let written = creds::rotate_into(&args.out, robot, args.valid_days)?;
        print_fleet_files(&args.out, &written);
        println!("copy robot-{robot}.json5 to {robot}, router-users.txt to the router's host, and restart the router");
        return Ok(());
    }
    let keys = Keys::new(&args.prefix)?;
    let robots = creds::parse_robots(&args.robots)?;
    let listen = args
        .listen
        .unwrap_or_else(|| creds::default_listen(args.tls, &args.connect));
    let connect = if args.connect.is_empty() {
        vec![creds::default_connect(&listen)?]
    } else {
        args.connect
    };
    let router_dir = match args.router_dir {
        Some(dir) => dir,
        None => std::path::absolute(&args.out)
            .with_context(|| format!("--out {}", args.out.display()))?,
    };
    let spec = FleetSpec {
        robots,
        keys,
        listen,
        connect,
        tls: args.tls,
        users_file_on_router: router_dir.join(creds::USERS_FILE).display().to_string(),
        valid_days: args.valid_days,
    };
    let written = creds::generate_into(&args.out, &spec, args.force)?;
    if Link::of(&spec.listen) == Some(Link::Tls) {
        tracing::warn!(listen = %spec.listen, "{}", creds::TLS_LINK_WARNING);
    }
    print_fleet_files(&args.out, &written);
    println!(
        "router: `zenohd -c {}` (it reads {}); planner: `serve --config planner.json5`; operator: `goal|status --config operator.json5`; robot X: `robot-agent run --robot X --config robot-X.json5`",
        creds::ROUTER_FILE,
        spec.users_file_on_router
    );
    Ok(())
}

fn print_fleet_files(dir: &Path, written: &[PathBuf]) {
    println!(
        "wrote {} files to {} (mode 0600):",
        written.len(),
        dir.display()
    );
    for path in written {
        println!("  {}", path.display());
    }
}
