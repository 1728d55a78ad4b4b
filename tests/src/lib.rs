//! Whole-system tests live in `tests/tests/`; this library holds what several of them need:
//! timeouts on every await, an in-process Zenoh router on loopback, a planner on a session
//! of its own, an agent loop on a task of its own, and a fleet's generated credentials; the
//! fuzzer of every decoder ([`fuzz`]), the fleet chaos run ([`chaos`]), and the ends of a ROS 2
//! robot's chain over `tb3-sim` ([`ros_chain`]).

pub mod chaos;
pub mod fuzz;
pub mod ros_chain;

use fleet_glue::flags::{open_on_free_loopback_port, Mode, ZenohArgs};
use fleet_glue::Link;
use fleet_sim::world::World;
use planner_server::server::{serve, ServerSettings};
use proto::clock::MonotonicClock;
use proto::RobotId;
use robot_agent::agent::{self, AgentSettings, AgentStats, Driver};
use std::future::Future;
use std::future::IntoFuture;
use std::path::PathBuf;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A world file of fleet-sim's `worlds/`.
pub fn world(name: &str) -> World {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../proto/fleet-sim/worlds")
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
        Self::start_with(ZenohArgs::loopback(Mode::Router, &[], &[])).await
    }

    /// A router as `args` say, on a free loopback port of the link protocol of their first
    /// listen endpoint.
    pub async fn start_with(args: ZenohArgs) -> Self {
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

/// A fleet's credentials as `planner-server fleet-credentials` writes them, in a folder of
/// their own that goes with the value.
#[derive(Debug)]
pub struct Credentials {
    /// The link: tcp/, or with certificates quic/ or tls/.
    pub link: Link,
    /// The folder of the files, removed when the credentials are dropped.
    dir: tempfile::TempDir,
}

impl Credentials {
    /// Generates the files of a fleet of `robots` under `prefix` on `link` (with
    /// certificates, as `--tls` makes them, when the link is encrypted). The endpoints
    /// written in them are placeholders: [`Self::router`] and [`Self::role`] replace them
    /// with the test router's.
    pub fn generate(robots: &[&str], prefix: &str, link: Link) -> Self {
        use planner_server::credentials::{self, FleetSpec};
        let tmp = tempfile::Builder::new()
            .prefix("fleet-creds-")
            .tempdir()
            .expect("temp dir");
        let robots: Vec<String> = robots.iter().map(|r| r.to_string()).collect();
        let spec = FleetSpec {
            robots: credentials::parse_robots(&robots).expect("robot ids"),
            keys: proto::keys::Keys::new(prefix).expect("prefix"),
            listen: link.endpoint("127.0.0.1:7447"),
            connect: vec![link.endpoint("127.0.0.1:7447")],
            tls: link.encrypted(),
            users_file_on_router: tmp
                .path()
                .join(credentials::USERS_FILE)
                .display()
                .to_string(),
            valid_days: 1,
        };
        credentials::generate_into(tmp.path(), &spec, false).expect("credentials");
        Self { link, dir: tmp }
    }

    /// The folder the files are in.
    pub fn dir(&self) -> &std::path::Path {
        self.dir.path()
    }

    pub fn file(&self, name: &str) -> PathBuf {
        self.dir().join(name)
    }

    /// The router, loaded from the generated `router.json5`.
    pub async fn router(&self) -> Router {
        Router::start_with(ZenohArgs {
            config: Some(self.file("router.json5")),
            listen: vec![self.link.endpoint("127.0.0.1:0")],
            no_multicast_scouting: true,
            ..ZenohArgs::default()
        })
        .await
    }

    /// The session flags of the role whose config is `file` (`planner.json5`,
    /// `robot-tb3_0.json5`, ...), dialling `router`.
    pub fn role(&self, file: &str, router: &Router) -> ZenohArgs {
        self.config_args(self.file(file), router)
    }

    /// The session flags of a config file `config` (which may be an edited copy of a
    /// generated one), dialling `router`.
    pub fn config_args(&self, config: PathBuf, router: &Router) -> ZenohArgs {
        ZenohArgs {
            config: Some(config),
            connect: vec![router.endpoint.clone()],
            no_multicast_scouting: true,
            ..ZenohArgs::default()
        }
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
        Self::start_with(&router.client(), settings).await
    }

    /// A planner on a session opened with `args` (a generated `planner.json5`, say).
    pub async fn start_with(args: &ZenohArgs, settings: &ServerSettings) -> Self {
        let session = within(Duration::from_secs(10), "planner session", args.open())
            .await
            .expect("planner session");
        Self::on(session, settings)
    }

    /// A planner on `session` (a router's own, say: the planner is then the router).
    pub fn on(session: zenoh::Session, settings: &ServerSettings) -> Self {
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

/// An agent loop (`run_agent`) on a task of its own, until [`AgentTask::stop`] gives it its
/// shutdown signal.
#[derive(Debug)]
pub struct AgentTask {
    pub stats: Arc<Mutex<AgentStats>>,
    halt: tokio::sync::oneshot::Sender<()>,
    task: tokio::task::JoinHandle<()>,
}

impl AgentTask {
    /// Runs `robot`'s agent loop on `session` with `driver` and `clock`, towards `goal`. Once
    /// the loop has
    /// ended, `goodbye` is handed the driver (to drop it where dropping may block, and to
    /// close what else the driver used), and `session` is closed.
    pub fn spawn<D, G, F>(
        session: zenoh::Session,
        robot: &str,
        mut driver: D,
        settings: AgentSettings,
        clock: MonotonicClock,
        goal: [f64; 2],
        goodbye: G,
    ) -> Self
    where
        D: Driver + 'static,
        G: FnOnce(D) -> F + Send + 'static,
        F: Future<Output = ()> + Send,
    {
        let stats = Arc::new(Mutex::new(AgentStats::default()));
        let (halt, halted) = tokio::sync::oneshot::channel::<()>();
        let st = stats.clone();
        let robot = RobotId::new(robot).expect("robot id");
        let task = tokio::spawn(async move {
            agent::run_agent(
                &session,
                robot,
                &mut driver,
                &settings,
                &clock,
                Some(goal),
                st,
                async {
                    let _ = halted.await;
                },
            )
            .await
            .expect("agent runs");
            goodbye(driver).await;
            let _ = session.close().await;
        });
        Self { stats, halt, task }
    }

    /// Stops the loop and waits, at most `limit`, for it and the goodbye to end.
    pub async fn stop(self, limit: Duration) {
        let _ = self.halt.send(());
        within(limit, "agent stops", self.task)
            .await
            .expect("agent task");
    }
}
