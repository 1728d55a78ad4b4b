//! A robot's network link: a TCP forwarder between its Zenoh session and the router. The
//! robots share one simulator (exact geometry between them), so they live in one process;
//! their traffic leaves it through the forwarder, whose connection to the router is made in
//! the robot's own network namespace where the machine allows ([`super::netns`]). There the
//! link goes down as a real one does, `ip link set down` in the namespace. Without namespaces
//! the forwarder itself stands in: while down it forwards nothing either way (and the
//! kernel's buffers fill, as they do behind a Wi-Fi link that dropped), and when it comes back
//! up what was queued flows on. A connection the router drops (it restarted) is dropped on the
//! robot's side too, so the robot's session reconnects, through the forwarder, as it would to
//! a real router.

use super::netns::Netns;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

/// How often a stalled direction looks whether the link is back.
const POLL: Duration = Duration::from_millis(5);

/// How long the forwarder tries to reach the router (it may be restarting, or the link down).
const CONNECT_TIMEOUT: Duration = Duration::from_secs(2);

/// One robot's link: up or down.
#[derive(Debug, Default)]
pub struct Link {
    down: AtomicBool,
    /// The robot's namespace, where the link is a veth pair; `None`: the forwarder's flag.
    netns: Option<Netns>,
}

impl Link {
    /// A link through the robot's namespace.
    pub fn through(netns: Netns) -> Self {
        Link {
            down: AtomicBool::new(false),
            netns: Some(netns),
        }
    }

    /// Takes the link down or brings it up: `ip link set` in the robot's namespace, or the
    /// forwarder's flag.
    pub fn set_down(&self, down: bool) -> Result<(), String> {
        match &self.netns {
            Some(ns) => ns.set_link(!down),
            None => {
                self.down.store(down, Ordering::SeqCst);
                Ok(())
            }
        }
    }

    pub fn is_down(&self) -> bool {
        self.down.load(Ordering::SeqCst)
    }

    async fn wait_up(&self) {
        while self.is_down() {
            tokio::time::sleep(POLL).await;
        }
    }
}

/// Listens on a free loopback port and forwards every connection to `upstream` over `link`
/// (from inside the link's namespace, when it has one); returns the endpoint the robot's
/// session connects to, and the task.
pub async fn forward(
    upstream: SocketAddr,
    link: Arc<Link>,
) -> std::io::Result<(String, tokio::task::JoinHandle<()>)> {
    let listener = TcpListener::bind("127.0.0.1:0").await?;
    let endpoint = format!("tcp/{}", listener.local_addr()?);
    let task = tokio::spawn(async move {
        while let Ok((robot_side, _)) = listener.accept().await {
            let link = link.clone();
            tokio::spawn(async move {
                // The router may be restarting, or the link down: the robot's session tries
                // again.
                let Ok(router_side) = connect(upstream, &link).await else {
                    return;
                };
                let _ = robot_side.set_nodelay(true);
                let _ = router_side.set_nodelay(true);
                let (robot_read, robot_write) = robot_side.into_split();
                let (router_read, router_write) = router_side.into_split();
                // Either direction ending (a side closed) ends both.
                tokio::select! {
                    _ = pipe(robot_read, router_write, &link) => {}
                    _ = pipe(router_read, robot_write, &link) => {}
                }
            });
        }
    });
    Ok((endpoint, task))
}

/// A connection to the router, in the link's namespace when it has one.
async fn connect(upstream: SocketAddr, link: &Link) -> std::io::Result<TcpStream> {
    let Some(ns) = link.netns.clone() else {
        return tokio::time::timeout(CONNECT_TIMEOUT, TcpStream::connect(upstream))
            .await
            .map_err(|_| std::io::ErrorKind::TimedOut)?;
    };
    // `Netns::connect` joins the namespace on a thread of its own; this one only waits.
    let stream = tokio::task::spawn_blocking(move || ns.connect(upstream, CONNECT_TIMEOUT))
        .await
        .map_err(std::io::Error::other)??;
    stream.set_nonblocking(true)?;
    TcpStream::from_std(stream)
}

/// Copies `from` to `to` while the link is up; stalls (reading nothing) while it is down.
async fn pipe(
    mut from: tokio::net::tcp::OwnedReadHalf,
    mut to: tokio::net::tcp::OwnedWriteHalf,
    link: &Link,
) {
    let mut buf = vec![0u8; 64 * 1024];
    loop {
        link.wait_up().await;
        let n = match from.read(&mut buf).await {
            Ok(0) | Err(_) => return,
            Ok(n) => n,
        };
        // Bytes read just as the link went down are held until it is back.
        link.wait_up().await;
        if to.write_all(&buf[..n]).await.is_err() {
            return;
        }
    }
}
