//! The files in deploy/ say what the code does: the example settings are the defaults, the
//! Zenoh configs load and connect, and the systemd units keep retrying as user `fleet`, in
//! order after the robot's ROS side, with the paths the README installs to.

use fleet_glue::flags::open_on_free_loopback_port;
use fleet_glue::flags::ZenohArgs;
use planner_server::server::ServerSettings;
use robot_agent::settings::AgentFile;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::time::Duration;

fn deploy(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy")
        .join(name)
}

#[test]
fn planner_toml_lists_the_defaults() {
    let text = std::fs::read_to_string(deploy("planner.toml")).expect("planner.toml");
    let settings: ServerSettings = toml::from_str(&text).expect("planner.toml parses");
    assert_eq!(settings, ServerSettings::default());
    settings.validate().expect("valid");
}

#[test]
fn agent_toml_lists_the_defaults() {
    let text = std::fs::read_to_string(deploy("agent.toml")).expect("agent.toml");
    let settings: AgentFile = toml::from_str(&text).expect("agent.toml parses");
    assert_eq!(settings, AgentFile::default());
    settings.validate().expect("valid");
}

fn with_config(name: &str, connect: &[String], listen: &[String]) -> ZenohArgs {
    ZenohArgs {
        mode: None,
        connect: connect.to_vec(),
        listen: listen.to_vec(),
        no_multicast_scouting: true,
        config: Some(deploy(name)),
    }
}

/// The router and client configs, pointed at loopback by flags, make a working fleet link.
#[tokio::test(flavor = "multi_thread", worker_threads = 2)]
async fn the_zenoh_configs_load_and_connect() {
    let router_args = with_config("zenoh/router.json5", &[], &[]);
    let config = router_args.to_config().expect("router.json5 loads");
    assert_eq!(config.get_json("mode").expect("mode"), "\"router\"");
    // The router keeps commands as long as the planner's own session does.
    for &(field, value) in fleet_glue::flags::BUSY_LINK_DEFAULTS {
        assert_eq!(config.get_json(field).expect(field), value, "{field}");
    }
    let limit = Duration::from_secs(20);
    let (router, endpoint) = tokio::time::timeout(limit, open_on_free_loopback_port(&router_args))
        .await
        .expect("in time")
        .expect("router opens");
    let client_args = with_config("zenoh/client.json5", std::slice::from_ref(&endpoint), &[]);
    let config = client_args.to_config().expect("client.json5 loads");
    assert_eq!(config.get_json("mode").expect("mode"), "\"client\"");
    let a = tokio::time::timeout(limit, client_args.open())
        .await
        .expect("in time")
        .expect("client opens");
    let b = tokio::time::timeout(limit, client_args.open())
        .await
        .expect("in time")
        .expect("client opens");
    let sub = a
        .declare_subscriber("deploy/check")
        .await
        .expect("subscriber");
    let got = tokio::time::timeout(limit, async {
        loop {
            b.put("deploy/check", vec![7u8]).await.expect("put");
            if let Ok(Ok(sample)) =
                tokio::time::timeout(Duration::from_millis(200), sub.recv_async()).await
            {
                break sample.payload().to_bytes().to_vec();
            }
        }
    })
    .await
    .expect("a sample crosses the router");
    assert_eq!(got, vec![7u8]);
    for s in [a, b, router] {
        s.close().await.expect("closes");
    }
}

/// One systemd unit file: its sections' keys, each with every value it was given, in order.
struct Unit {
    name: String,
    sections: BTreeMap<String, BTreeMap<String, Vec<String>>>,
}

impl Unit {
    fn read(name: &str) -> Unit {
        let text = std::fs::read_to_string(deploy(&format!("systemd/{name}")))
            .unwrap_or_else(|e| panic!("deploy/systemd/{name}: {e}"));
        let mut sections: BTreeMap<String, BTreeMap<String, Vec<String>>> = BTreeMap::new();
        let mut section = None;
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') || line.starts_with(';') {
                continue;
            }
            if let Some(head) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
                section = Some(head.to_string());
                continue;
            }
            let (key, value) = line
                .split_once('=')
                .unwrap_or_else(|| panic!("{name} line {}: not key=value: {line}", i + 1));
            assert!(
                !value.ends_with('\\'),
                "{name}: continued lines are not read here"
            );
            let section = section
                .clone()
                .unwrap_or_else(|| panic!("{name} line {}: a key before any section", i + 1));
            sections
                .entry(section)
                .or_default()
                .entry(key.trim().to_string())
                .or_default()
                .push(value.trim().to_string());
        }
        Unit {
            name: name.to_string(),
            sections,
        }
    }

    /// Every value of `key` in `section`.
    fn all(&self, section: &str, key: &str) -> Vec<String> {
        self.sections
            .get(section)
            .and_then(|s| s.get(key))
            .cloned()
            .unwrap_or_default()
    }

    /// The one value of `key` in `section`.
    fn one(&self, section: &str, key: &str) -> String {
        match self.all(section, key).as_slice() {
            [v] => v.clone(),
            other => panic!(
                "{}: [{section}] {key} given {} times",
                self.name,
                other.len()
            ),
        }
    }

    /// The units a list-valued key names, every assignment split on blanks.
    fn names(&self, section: &str, key: &str) -> BTreeSet<String> {
        self.all(section, key)
            .iter()
            .flat_map(|v| v.split_whitespace().map(str::to_string))
            .collect()
    }

    /// ExecStart's program and arguments.
    fn exec_start(&self) -> Vec<String> {
        self.one("Service", "ExecStart")
            .split_whitespace()
            .map(str::to_string)
            .collect()
    }
}

const FLEET_UNITS: [&str; 3] = [
    "robot-agent.service",
    "planner-server.service",
    "zenohd.service",
];
const ROS_UNITS: [&str; 2] = ["rmw-zenohd.service", "turtlebot3-bringup.service"];

fn readme() -> String {
    std::fs::read_to_string(deploy("../README.md")).expect("README.md")
}

/// Where the README's `install` commands put files: `install SRC... DIR/` puts each SRC's
/// file name in DIR, `install SRC DEST` puts it at DEST. Options and their values are skipped;
/// `install -d` (folders) is left out.
fn readme_install_paths(readme: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in readme.lines() {
        let Some(at) = line.find("sudo install ") else {
            continue;
        };
        let words: Vec<&str> = line[at + "sudo install ".len()..]
            .split('#')
            .next()
            .unwrap_or_default()
            .split_whitespace()
            .take_while(|w| !w.starts_with('`') && *w != "&&")
            .collect();
        if words.contains(&"-d") {
            continue;
        }
        let mut operands = Vec::new();
        let mut i = 0;
        while i < words.len() {
            match words[i] {
                "-m" | "-o" | "-g" => i += 2,
                w if w.starts_with('-') => i += 1,
                w => {
                    operands.push(w);
                    i += 1;
                }
            }
        }
        let Some((dest, sources)) = operands.split_last() else {
            continue;
        };
        if let Some(dir) = dest.strip_suffix('/') {
            for source in sources {
                let file = source.rsplit('/').next().unwrap_or(source);
                out.insert(format!("{dir}/{file}"));
            }
        } else {
            out.insert(dest.to_string());
        }
    }
    out
}

#[test]
fn the_readme_installs_each_binary_in_one_place() {
    let paths = readme_install_paths(&readme());
    for binary in ["planner-server", "robot-agent", "zenohd"] {
        let places: Vec<&String> = paths
            .iter()
            .filter(|p| p.rsplit('/').next() == Some(binary))
            .collect();
        assert_eq!(
            places,
            vec![&format!("/usr/local/bin/{binary}")],
            "README installs {binary} at {places:?}"
        );
    }
    // The parser reads the forms the README uses.
    let sample = "sudo install a/planner-server b/robot-agent /usr/local/bin/\n\
        ssh pi sudo install -m 755 /tmp/robot-agent /opt/x/robot-agent\n\
        sudo install -d -o fleet /etc/fleet/zenoh\n\
        sudo install -o fleet -g fleet -m 600 s/robot-tb3_0.json5 /etc/fleet/zenoh/client.json5   # robot";
    let got: Vec<String> = readme_install_paths(sample).into_iter().collect();
    assert_eq!(
        got,
        [
            "/etc/fleet/zenoh/client.json5",
            "/opt/x/robot-agent",
            "/usr/local/bin/planner-server",
            "/usr/local/bin/robot-agent",
        ]
    );
}

/// Every unit retries for ever, as a named user, needs no other unit to start, and starts at
/// boot.
#[test]
fn every_unit_keeps_retrying_as_a_named_user() {
    let shipped: BTreeSet<String> = std::fs::read_dir(deploy("systemd"))
        .expect("deploy/systemd")
        .map(|e| e.expect("entry").file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".service"))
        .collect();
    let expected: BTreeSet<String> = FLEET_UNITS
        .iter()
        .chain(&ROS_UNITS)
        .map(|s| s.to_string())
        .collect();
    assert_eq!(shipped, expected, "the units deploy/systemd ships");
    let readme = readme();
    for name in &shipped {
        let unit = Unit::read(name);
        assert!(
            readme.contains(name.as_str()),
            "README does not name {name}"
        );
        assert_eq!(
            unit.one("Unit", "StartLimitIntervalSec"),
            "0",
            "{name}: systemd stops restarting after StartLimitBurst quick exits"
        );
        assert!(
            unit.all("Service", "StartLimitIntervalSec").is_empty(),
            "{name}: StartLimitIntervalSec belongs in [Unit]"
        );
        assert_eq!(unit.one("Service", "Restart"), "always", "{name}");
        let restart_s: f64 = unit
            .one("Service", "RestartSec")
            .parse()
            .unwrap_or_else(|e| panic!("{name}: RestartSec in whole seconds: {e}"));
        assert!(
            (1.0..=10.0).contains(&restart_s),
            "{name}: RestartSec {restart_s}"
        );
        let user = unit.one("Service", "User");
        assert!(!user.is_empty() && user != "root", "{name}: User={user}");
        for dynamic in unit.all("Service", "DynamicUser") {
            assert_eq!(
                dynamic, "no",
                "{name}: a dynamic user cannot own the credential files"
            );
        }
        for hard in ["Requires", "Requisite", "BindsTo", "PartOf"] {
            assert!(
                unit.all("Unit", hard).is_empty(),
                "{name}: {hard}= makes a missing or failed unit stop this one; use Wants="
            );
        }
        assert_eq!(
            unit.one("Install", "WantedBy"),
            "multi-user.target",
            "{name}"
        );
        // Every unit it orders after or pulls in is a target or one of the shipped units.
        for other in unit
            .names("Unit", "After")
            .union(&unit.names("Unit", "Wants"))
        {
            assert!(
                other.ends_with(".target") || shipped.contains(other),
                "{name}: {other} is neither a target nor a unit of deploy/systemd"
            );
        }
    }
}

#[test]
fn the_fleet_units_run_as_fleet_with_the_readmes_paths() {
    let installed = readme_install_paths(&readme());
    let sysusers = std::fs::read_to_string(deploy("systemd/fleet.sysusers.conf"))
        .expect("fleet.sysusers.conf");
    assert!(
        sysusers
            .lines()
            .any(|l| l.split_whitespace().take(2).eq(["u", "fleet"])),
        "fleet.sysusers.conf makes no user fleet"
    );
    for name in FLEET_UNITS {
        let unit = Unit::read(name);
        assert_eq!(unit.one("Service", "User"), "fleet", "{name}");
        assert_eq!(unit.one("Service", "Group"), "fleet", "{name}");
        let exec = unit.exec_start();
        let program = exec[0].trim_start_matches(['-', '@', '+', '!', ':']);
        assert!(
            installed.contains(program),
            "{name}: ExecStart runs {program}, which the README does not install (it installs {installed:?})"
        );
        assert_eq!(
            Some(name.trim_end_matches(".service")),
            program.rsplit('/').next(),
            "{name}"
        );
        // Every file it reads from /etc/fleet is a deploy/ file the README copies there.
        let files: Vec<&String> = exec
            .iter()
            .filter(|a| a.starts_with("/etc/fleet/"))
            .collect();
        assert!(!files.is_empty(), "{name}: reads nothing from /etc/fleet");
        for file in files {
            let shipped = deploy(file.trim_start_matches("/etc/fleet/"));
            assert!(
                shipped.is_file(),
                "{name}: {file} is not a file of deploy/ ({})",
                shipped.display()
            );
        }
    }
    assert!(
        readme()
            .contains("sudo cp -r deploy/planner.toml deploy/agent.toml deploy/zenoh /etc/fleet/"),
        "README no longer copies deploy/'s files to /etc/fleet"
    );
}

#[test]
fn the_agent_starts_after_the_robots_ros_side_without_needing_it() {
    let agent = Unit::read("robot-agent.service");
    for needed in [
        "network-online.target",
        "rmw-zenohd.service",
        "turtlebot3-bringup.service",
    ] {
        assert!(
            agent.names("Unit", "After").contains(needed),
            "robot-agent: not After={needed}"
        );
        assert!(
            agent.names("Unit", "Wants").contains(needed),
            "robot-agent: not Wants={needed}"
        );
    }
    assert!(agent
        .names("Service", "SupplementaryGroups")
        .contains("dialout"));
    assert_eq!(
        agent.one("Service", "EnvironmentFile"),
        "/etc/fleet/robot.env"
    );
    let bringup = Unit::read("turtlebot3-bringup.service");
    assert!(bringup
        .names("Unit", "After")
        .contains("rmw-zenohd.service"));
    let exec = bringup.one("Service", "ExecStart");
    assert!(
        exec.contains("ros2 launch turtlebot3_bringup robot.launch.py"),
        "{exec}"
    );
    let router = Unit::read("rmw-zenohd.service").one("Service", "ExecStart");
    assert!(
        router.contains("ros2 run rmw_zenoh_cpp rmw_zenohd"),
        "{router}"
    );
    // The README runs the same commands by hand.
    let readme = readme();
    for command in [
        "ros2 run rmw_zenoh_cpp rmw_zenohd",
        "ros2 launch turtlebot3_bringup robot.launch.py",
    ] {
        assert!(readme.contains(command), "README: {command}");
    }
    let planner = Unit::read("planner-server.service");
    assert!(planner.names("Unit", "After").contains("zenohd.service"));
}

/// The zenohd the README installs is the zenoh release the binaries are built on.
#[test]
fn the_readme_installs_the_zenohd_of_the_lock_file() {
    let lock = std::fs::read_to_string(deploy("../Cargo.lock")).expect("Cargo.lock");
    let version = lock
        .split("[[package]]")
        .find(|p| p.contains("\nname = \"zenoh\"\n"))
        .and_then(|p| p.lines().find_map(|l| l.strip_prefix("version = ")))
        .map(|v| v.trim_matches('"').to_string())
        .expect("zenoh in Cargo.lock");
    let install = format!("cargo install zenohd --version {version} --locked");
    assert!(
        readme().contains(&install),
        "README should install zenohd {version}: `{install}`"
    );
}

/// The README's `/etc/fleet/robot.env`, read as systemd reads an environment file (a whole
/// line is the value: no trailing comments), gives values the agent takes.
#[test]
fn the_readmes_robot_env_is_taken_by_the_agent() {
    let readme = readme();
    let at = readme
        .find("ROBOT_ID=tb3_0\n")
        .expect("README shows a robot.env");
    let block = &readme[at..at + readme[at..].find("```").expect("its code block ends")];
    let vars: BTreeMap<&str, &str> = block
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(|l| {
            l.split_once('=')
                .unwrap_or_else(|| panic!("not KEY=VALUE: {l}"))
        })
        .collect();
    for key in ["ROBOT_ID", "DRIVER", "ROS_DOMAIN_ID", "FLEET_ROUTER"] {
        assert!(vars.contains_key(key), "README's robot.env has no {key}");
    }
    let env = robot_agent::overrides::AgentEnvironment::parse(
        vars.get("ROS_DOMAIN_ID").map(std::ffi::OsStr::new),
    )
    .expect("ROS_DOMAIN_ID");
    assert_eq!(env.ros_domain_id, Some(0));
    let routers = fleet_glue::env::fleet_router(vars.get("FLEET_ROUTER").map(std::ffi::OsStr::new))
        .expect("FLEET_ROUTER");
    assert_eq!(routers.len(), 1);
    // What a trailing comment would have done.
    assert!(
        robot_agent::overrides::AgentEnvironment::parse(Some(std::ffi::OsStr::new(
            "0   # the domain"
        )))
        .is_err()
    );
}
