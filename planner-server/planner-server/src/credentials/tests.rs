//! Tests of generating and rotating a whole fleet and writing it out, and of the endpoint
//! checks, which need the same example fleet.

use super::endpoints::endpoint_parts;
use super::users::PASSWORD_CHARS;
use super::*;
use fleet_glue::Link;
use proto::keys::Keys;
use proto::RobotId;
use rand::SeedableRng;

fn spec(tls: bool) -> FleetSpec {
    let link = if tls { "quic" } else { "tcp" };
    FleetSpec {
        robots: parse_robots(&["tb3_0".into(), "tb3_1".into()]).expect("robots"),
        keys: Keys::default(),
        listen: format!("{link}/0.0.0.0:7447"),
        connect: vec![format!("{link}/192.168.1.10:7447")],
        tls,
        users_file_on_router: "/etc/fleet/router-users.txt".into(),
        valid_days: 365,
    }
}

fn rng() -> rand_chacha::ChaCha8Rng {
    rand_chacha::ChaCha8Rng::seed_from_u64(1)
}

#[test]
fn endpoints_are_checked_against_tls() {
    for encrypted in ["quic", "tls"] {
        let mut s = spec(false);
        s.listen = format!("{encrypted}/0.0.0.0:7447");
        let e = s.validate().expect_err("without --tls").to_string();
        assert!(
            e.starts_with("--listen") && e.contains("needs --tls"),
            "{e}"
        );
        let mut s = spec(true);
        s.listen = format!("{encrypted}/0.0.0.0:7447");
        s.connect = vec![format!("{encrypted}/10.0.0.1:7447")];
        s.validate().expect("either encrypted link with --tls");
    }
    for (listen, connect) in [("quic", "tcp"), ("quic", "tls"), ("tls", "quic")] {
        let mut s = spec(true);
        s.listen = format!("{listen}/0.0.0.0:7447");
        s.connect = vec![format!("{connect}/10.0.0.1:7447")];
        let e = s.validate().expect_err("another link").to_string();
        let says = format!("listens on {listen}/");
        assert!(e.starts_with("--connect") && e.contains(&says), "{e}");
    }
    let mut s = spec(true);
    s.listen = "tcp/0.0.0.0:7447".into();
    let e = s.validate().expect_err("--tls on tcp/").to_string();
    assert!(e.starts_with("--listen") && e.contains("quic/"), "{e}");
    // A rotation keeps the robot's own endpoints, checked the same way.
    let client = |connect: &[&str], tls| ClientLink {
        connect: connect.iter().map(|c| c.to_string()).collect(),
        tls,
        valid_days: 1,
    };
    client(&["quic/10.0.0.1:7447"], true)
        .validate()
        .expect("quic/ with certificates");
    client(&["tcp/10.0.0.1:7447"], false)
        .validate()
        .expect("tcp/ without");
    for (connect, tls, says) in [
        (&["quic/10.0.0.1:7447"][..], false, "needs --tls"),
        (&["tcp/10.0.0.1:7447"][..], true, "quic/"),
        (
            &["quic/10.0.0.1:7447", "tls/10.0.0.1:7447"][..],
            true,
            "listens on quic/",
        ),
        (&[][..], true, "no endpoint"),
    ] {
        let e = client(connect, tls)
            .validate()
            .expect_err("refused")
            .to_string();
        assert!(
            e.starts_with("--connect") && e.contains(says),
            "{connect:?}: {e}"
        );
    }
    assert_eq!(default_listen(true, &[]), "quic/0.0.0.0:7447");
    assert_eq!(default_listen(false, &[]), "tcp/0.0.0.0:7447");
    let tls_client = ["tls/192.168.1.10:7447".to_string()];
    assert_eq!(default_listen(true, &tls_client), "tls/0.0.0.0:7447");
    let e = default_connect("tcp/0.0.0.0:7447")
        .expect_err("every interface")
        .to_string();
    assert!(e.contains("--connect tcp/192.168.1.10:7447"), "{e}");
    assert_eq!(
        default_connect("tcp/127.0.0.1:7447").expect("loopback"),
        "tcp/127.0.0.1:7447"
    );
    for bad in [
        "127.0.0.1:7447",
        "udp/1.2.3.4:7447",
        "tcp/1.2.3.4",
        "tcp/1.2.3.4:http",
    ] {
        assert!(endpoint_parts("--listen", bad).is_err(), "{bad}");
    }
    assert_eq!(
        endpoint_parts("--connect", "tls/[::1]:7447?iface=eth0").expect("ipv6"),
        (Link::Tls, "::1".into())
    );
}

#[test]
fn every_file_is_a_config_zenoh_reads() {
    for tls in [false, true] {
        let files = generate(&spec(tls), &mut rng()).expect("generates");
        let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
        let mut expect = vec![
            "router.json5",
            "router-users.txt",
            "planner.json5",
            "operator.json5",
            "robot-tb3_0.json5",
            "robot-tb3_1.json5",
        ];
        if tls {
            expect.extend(["ca.pem", "ca-key.pem"]);
        }
        assert_eq!(names, expect);
        for f in files.iter().filter(|f| f.name.ends_with(".json5")) {
            let config = zenoh::Config::from_json5(&f.text)
                .unwrap_or_else(|e| panic!("{} (tls {tls}): {e}", f.name));
            let text = format!("{config:?}");
            assert!(!text.is_empty());
        }
        let users = parse_users(&files[1].text);
        assert_eq!(users.len(), 4);
        assert!(users.values().all(|p| p.len() == PASSWORD_CHARS));
        let robot = &files[4].text;
        assert!(robot.contains(&users["tb3_0"]) && !robot.contains(&users["tb3_1"]));
        assert!(robot.contains("\"user\": \"tb3_0\""));
    }
}

#[test]
fn rotation_changes_one_password_and_keeps_the_others() {
    let s = spec(true);
    let files = generate(&s, &mut rng()).expect("generates");
    let find = |name: &str| {
        files
            .iter()
            .find(|f| f.name == name)
            .expect(name)
            .text
            .clone()
    };
    let ca = Pem {
        cert: find(CA_FILE),
        key: find(CA_KEY_FILE),
    };
    let robot = RobotId::new("tb3_1").expect("id");
    let mut other_rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let link = ClientLink {
        connect: s.connect.clone(),
        tls: s.tls,
        valid_days: s.valid_days,
    };
    let out = rotate(&link, &robot, &find(USERS_FILE), Some(ca), &mut other_rng).expect("rotates");
    let (before, after) = (parse_users(&find(USERS_FILE)), parse_users(&out[0].text));
    assert_ne!(before["tb3_1"], after["tb3_1"]);
    for u in ["tb3_0", "planner", "operator"] {
        assert_eq!(before[u], after[u]);
    }
    assert_eq!(out[1].name, "robot-tb3_1.json5");
    assert!(out[1].text.contains(&after["tb3_1"]));
    let ghost = RobotId::new("tb3_9").expect("id");
    let e = rotate(&link, &ghost, &find(USERS_FILE), None, &mut other_rng).expect_err("unknown");
    assert!(e.to_string().contains("--force"), "{e}");
}

#[test]
fn files_are_private_and_never_silently_replaced() {
    use std::os::unix::fs::PermissionsExt as _;
    let tmp = tempfile::tempdir().expect("temp dir");
    let dir = tmp.path().join("fleet");
    let files = generate(&spec(false), &mut rng()).expect("generates");
    let written = write_files(&dir, &files, false, &[]).expect("writes");
    for p in &written {
        let mode = std::fs::metadata(p).expect("meta").permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{}", p.display());
    }
    let e = write_files(&dir, &files, false, &[]).expect_err("exists");
    assert!(e.to_string().contains("--force"), "{e}");
    std::fs::set_permissions(&written[0], std::fs::Permissions::from_mode(0o644)).expect("chmod");
    write_files(&dir, &files, true, &[]).expect("forced");
    let mode = std::fs::metadata(&written[0])
        .expect("meta")
        .permissions()
        .mode()
        & 0o777;
    assert_eq!(mode, 0o600);
}
