//! A robot's network link, as a TCP forwarder between its Zenoh session and the router that
//! can be taken down: while down it forwards nothing either way (and the kernel's buffers
//! fill, as they do behind a Wi-Fi link that dropped), and when it comes back up what was
//! queued flows on. A connection the router drops (it restarted) is dropped on the robot's
//! side too, so the robot's session reconnects, through the forwarder, as it would to a real
//! router.

use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::net::{TcpListener, TcpStream};

/// How often a stalled direction looks whether the link is back.
const POLL: Duration = Duration::from_millis(5);

/// One robot's link: up or down.
#[derive(Debug, Default)]
pub struct Link {
    down: AtomicBool,
}

impl Link {
    pub fn set_down(&self, down: bool) {
        self.down.store(down, Ordering::SeqCst);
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

/// Listens on a free loopback port and forwards every connection to `upstream` over `link`;
/// returns the endpoint the robot's session connects to, and the task.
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
                // The router may be restarting: the robot's session tries again.
                let Ok(router_side) = TcpStream::connect(upstream).await else {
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
