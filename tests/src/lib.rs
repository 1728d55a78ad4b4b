//! Whole-system tests live in `tests/tests/`; this library holds what several of them need:
//! timeouts on every await, an in-process Zenoh router on loopback, and a planner on a
//! session of its own.

use fleet_glue::flags::{open_on_free_loopback_port, Mode, ZenohArgs};
use fleet_sim::world::World;
use planner_server::server::{serve, ServerSettings};
use std::future::IntoFuture;
use std::path::PathBuf;
use std::time::Duration;

/// A world file shipped in `deploy/worlds/`.
pub fn world(name: &str) -> World {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../deploy/worlds")
        .join(name);
    World::from_file(&path).expect("world file")
}

/// Fails the test instead of hanging it.
pub async fn within<T>(limit: Duration, what: &str, f: impl IntoFuture<Output = T>) -> T {
    match tokio::time::timeout(limit, f).await {
        Ok(v) => v,
        Err(_) => panic!("{what}: not done within {limit:?}"),
    }
}

/// Polls `cond` every 50 ms until it holds; panics after `limit`.
pub async fn wait_for(limit: Duration, what: &str, mut cond: impl FnMut() -> bool) {
    within(limit, what, async {
        while !cond() {
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
    })
    .await
}

/// A Zenoh router on a free loopback port.
#[derive(Debug)]
pub struct Router {
    pub endpoint: String,
    pub port: u16,
    pub session: zenoh::Session,
}

impl Router {
    pub async fn start() -> Self {
        let args = ZenohArgs::loopback(Mode::Router, &[], &[]);
        let (session, endpoint) = within(
            Duration::from_secs(30),
            "router",
            open_on_free_loopback_port(&args),
        )
        .await
        .expect("router opens");
        let port = endpoint
            .rsplit(':')
            .next()
            .and_then(|p| p.parse().ok())
            .expect("the endpoint ends in its port");
        Self {
            endpoint,
            port,
            session,
        }
    }

    pub fn client(&self) -> ZenohArgs {
        ZenohArgs::loopback(Mode::Client, std::slice::from_ref(&self.endpoint), &[])
    }
}

/// A planner served on its own client session.
#[derive(Debug)]
pub struct Planner {
    pub session: zenoh::Session,
    pub task: tokio::task::JoinHandle<Result<(), planner_server::server::ServerError>>,
}

impl Planner {
    pub async fn start(router: &Router, settings: &ServerSettings) -> Self {
        let session = within(
            Duration::from_secs(10),
            "planner session",
            router.client().open(),
        )
        .await
        .expect("planner session");
        let task = tokio::spawn(serve(
            session.clone(),
            settings.clone(),
            None,
            std::future::pending(),
        ));
        Self { session, task }
    }

    /// As a crash looks to the fleet: the planning stops at once and the session goes.
    pub async fn kill(&self) {
        self.task.abort();
        let _ = within(Duration::from_secs(10), "planner close", async {
            self.session.close().await
        })
        .await;
    }
}
