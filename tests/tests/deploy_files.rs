//! The files in deploy/ say what the code does: the example settings are the defaults, and
//! the Zenoh configs load and connect.

use fleet_glue::flags::open_on_free_loopback_port;
use fleet_glue::flags::ZenohArgs;
use planner_server::server::ServerSettings;
use robot_agent::settings::AgentFile;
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
