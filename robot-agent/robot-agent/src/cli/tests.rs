use super::*;
use clap::CommandFactory;
use proto::lidar::LidarModel;
use robot_agent::drivers::DriverKind;
use robot_agent::ros2::graph::Distro;
use robot_agent::ros2::link::Transport;

fn parse(args: &[&str]) -> Result<Command, clap::Error> {
    Cli::try_parse_from(std::iter::once("robot-agent").chain(args.iter().copied()))
        .map(|cli| cli.command)
}

fn run(args: &[&str]) -> run::RunArgs {
    let mut all = vec!["run", "--robot", "tb3_0"];
    all.extend_from_slice(args);
    match parse(&all) {
        Ok(Command::Run(args)) => *args,
        other => panic!("{all:?}: {other:?}"),
    }
}

#[test]
fn the_command_line_is_consistent() {
    Cli::command().debug_assert();
}

#[test]
fn named_values_parse_through_their_choice_tables() {
    let a = run(&[]);
    assert_eq!(a.driver, DriverKind::Sim, "the default");
    let a = run(&[
        "--driver",
        "tb3",
        "--ros-distro",
        "humble",
        "--ros-transport",
        "bridge",
        "--lidar-model",
        "lds-03",
    ]);
    assert_eq!(a.driver, DriverKind::Tb3);
    let o = a.overrides();
    assert_eq!(o.ros2.distro, Some(Distro::Humble));
    assert_eq!(o.ros2.transport, Some(Transport::Bridge));
    assert_eq!(o.lidar_model, Some(LidarModel::Lds03));
    for bad in [
        ["--driver", "Sim"],
        ["--ros-distro", "rolling"],
        ["--ros-transport", "dds"],
        ["--lidar-model", "ld19"],
    ] {
        let err = parse(&["run", "--robot", "tb3_0", bad[0], bad[1]]).expect_err("refused");
        assert_eq!(err.kind(), clap::error::ErrorKind::InvalidValue, "{bad:?}");
    }
}

#[test]
fn a_lidar_model_reads_in_every_spelling_it_always_has() {
    for (spelling, model) in [
        ("lds-01", LidarModel::Lds01),
        ("lds01", LidarModel::Lds01),
        ("LDS-02", LidarModel::Lds02),
        ("lds_03", LidarModel::Lds03),
    ] {
        let a = run(&["--lidar-model", spelling]);
        assert_eq!(a.overrides().lidar_model, Some(model), "{spelling}");
        let parsed = parse(&[
            "tb3-emulate",
            "--world",
            "paper",
            "--robot",
            "tb3_0",
            "--lidar-model",
            spelling,
        ]);
        assert!(
            matches!(parsed, Ok(Command::Tb3Emulate(ref e)) if e.lidar_model == Some(model)),
            "{spelling}: {parsed:?}"
        );
    }
}

#[test]
fn flags_left_out_override_nothing() {
    let a = run(&[]);
    assert_eq!(a.overrides(), Default::default());
    let a = run(&[
        "--hold-ms",
        "120",
        "--ros-namespace",
        "/tb3_1",
        "--opencr",
        "/dev/x",
    ]);
    let o = a.overrides();
    assert_eq!(o.hold_ms, Some(120));
    assert_eq!((o.mode, o.nominal_timeout_ms), (None, None));
    let f = run(&[
        "--agent-mode",
        "filter",
        "--nominal-timeout-ms",
        "250",
        "--ros-cmd-in",
        "nav_cmd",
        "--ros-cmd-in-type",
        "twist",
        "-m",
        "client",
    ])
    .overrides();
    assert_eq!(f.mode, Some(robot_agent::agent::AgentMode::Filter));
    assert_eq!(f.nominal_timeout_ms, Some(250));
    assert_eq!(f.ros2.cmd_in_topic.as_deref(), Some("nav_cmd"));
    assert_eq!(f.ros2.stamped_cmd_in, Some(false));
    assert!(parse(&["run", "--robot", "r", "--agent-mode", "teleop"]).is_err());
    assert_eq!(o.ros2.namespace.as_deref(), Some("/tb3_1"));
    assert_eq!(o.opencr.as_deref(), Some("/dev/x"));
    assert_eq!((o.prefix, o.lidar), (None, None));
}
