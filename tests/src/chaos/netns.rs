//! Network namespaces for the chaos run, where the machine allows them (root, and `ip` from
//! iproute2): each planner, and each robot's link, in a namespace of its own, joined to the
//! run's own namespace (the router's) by a veth pair. A link then goes down as a real one does:
//! `ip link set down` on the robot's end, after which the kernel routes nothing through it, TCP
//! retransmits with its own backoff, and what was queued flows on when the link is back.
//!
//! Addresses are link-local IPv4 (169.254.A.0/24 cut into /30s, one per pair), with A chosen
//! free on this machine; nothing is reachable from outside, and the namespaces are deleted when
//! the run ends (and, at the next run's start, when a run that made them died first).

use std::fs::File;
use std::io;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, TcpStream};
use std::os::fd::AsRawFd;
use std::process::{Command, Stdio};
use std::time::Duration;

/// What every namespace of a chaos run is named after: `fleet-chaos-<pid>-<member>`.
const NAME_PREFIX: &str = "fleet-chaos-";

/// The name of the link inside each namespace.
pub const UPLINK: &str = "uplink";

/// One member's namespace: its name, its veth pair, and the pair's addresses.
#[derive(Clone, Debug)]
pub struct Netns {
    pub name: String,
    /// The router's side of the pair: the address the member reaches the router at.
    pub host_addr: Ipv4Addr,
    /// The member's side.
    pub inside_addr: Ipv4Addr,
}

impl Netns {
    /// Takes the member's link down or brings it up again, as `ip link set` in its namespace.
    pub fn set_link(&self, up: bool) -> Result<(), String> {
        ip(&[
            "-n",
            &self.name,
            "link",
            "set",
            UPLINK,
            if up { "up" } else { "down" },
        ])
    }

    /// A TCP connection to `to`, made from inside the namespace: the socket belongs to it for
    /// its whole life, whichever thread then reads it. A thread of its own joins the namespace
    /// and ends, so that no thread of the run (tokio's pools among them) is left in it.
    pub fn connect(&self, to: SocketAddr, timeout: Duration) -> io::Result<TcpStream> {
        let path = format!("/run/netns/{}", self.name);
        std::thread::spawn(move || {
            let ns = File::open(&path)?;
            nix::sched::setns(ns.as_raw_fd(), nix::sched::CloneFlags::CLONE_NEWNET)
                .map_err(io::Error::from)?;
            TcpStream::connect_timeout(&to, timeout)
        })
        .join()
        .map_err(|_| io::Error::other("the thread that connects in a namespace panicked"))?
    }

    /// `ip netns exec <name>`: what a command is prefixed with to run in the namespace (`ip`
    /// execs it, so the child's pid is the command's).
    pub fn exec_prefix(&self) -> [&str; 3] {
        ["netns", "exec", &self.name]
    }
}

/// The run's namespaces; dropping it deletes them (and with them their veth pairs).
#[derive(Debug)]
pub struct Namespaces {
    pub members: Vec<Netns>,
}

impl Namespaces {
    /// A namespace per member (short names: `p1`, `r0`), or why the machine does not allow it.
    pub fn create(members: &[String]) -> Result<Self, String> {
        remove_stale();
        let pid = std::process::id();
        let block = free_block()?;
        let mut made = Namespaces {
            members: Vec::new(),
        };
        for (k, member) in members.iter().enumerate() {
            let base = u8::try_from(4 * k).map_err(|_| "too many namespaces for one /24")?;
            let ns = Netns {
                name: format!("{NAME_PREFIX}{pid}-{member}"),
                host_addr: Ipv4Addr::new(169, 254, block, base + 1),
                inside_addr: Ipv4Addr::new(169, 254, block, base + 2),
            };
            // Interface names hold 15 bytes: the pid's last five digits tell runs apart.
            let host_dev = format!("fc{}{member}", pid % 100_000);
            ip(&["netns", "add", &ns.name])?;
            // Pushed first, so that a failure below still deletes what was made.
            made.members.push(ns.clone());
            ip(&[
                "link", "add", &host_dev, "type", "veth", "peer", "name", UPLINK, "netns", &ns.name,
            ])?;
            ip(&[
                "addr",
                "add",
                &format!("{}/30", ns.host_addr),
                "dev",
                &host_dev,
            ])?;
            ip(&["link", "set", &host_dev, "up"])?;
            ip(&[
                "-n",
                &ns.name,
                "addr",
                "add",
                &format!("{}/30", ns.inside_addr),
                "dev",
                UPLINK,
            ])?;
            ip(&["-n", &ns.name, "link", "set", "lo", "up"])?;
            ns.set_link(true)?;
        }
        Ok(made)
    }

    /// The member's namespace, by its short name.
    pub fn member(&self, member: &str) -> Option<&Netns> {
        let suffix = format!("-{member}");
        self.members.iter().find(|ns| ns.name.ends_with(&suffix))
    }
}

impl Drop for Namespaces {
    fn drop(&mut self) {
        for ns in &self.members {
            if let Err(e) = ip(&["netns", "del", &ns.name]) {
                tracing::warn!(%e, "deleting the chaos run's namespace {}", ns.name);
            }
        }
    }
}

/// The address the router listens on for this member, as a socket address on `port`.
pub fn router_addr(ns: &Netns, port: u16) -> SocketAddr {
    SocketAddr::V4(SocketAddrV4::new(ns.host_addr, port))
}

/// Runs `ip ARGS`; its complaint, with the command, when it fails.
fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .stdin(Stdio::null())
        .output()
        .map_err(|e| format!("`ip` (iproute2): {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "`ip {}`: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// The third byte of a 169.254.A.0/24 no interface of this machine has an address in.
fn free_block() -> Result<u8, String> {
    let out = Command::new("ip")
        .args(["-4", "-o", "addr", "show"])
        .output()
        .map_err(|e| format!("`ip` (iproute2): {e}"))?;
    let text = String::from_utf8_lossy(&out.stdout);
    // 169.254.169.0/24 holds the cloud metadata address: never that one.
    (100..=168u8)
        .find(|a| !text.contains(&format!(" 169.254.{a}.")))
        .ok_or_else(|| "no free 169.254.A.0/24 for the chaos run's links".into())
}

/// Deletes the namespaces of earlier runs whose process is gone (a run killed before its end).
fn remove_stale() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let name = line.split_whitespace().next().unwrap_or_default();
        let Some(rest) = name.strip_prefix(NAME_PREFIX) else {
            continue;
        };
        let pid = rest.split('-').next().unwrap_or_default();
        if !pid.is_empty() && !std::path::Path::new(&format!("/proc/{pid}")).exists() {
            let _ = ip(&["netns", "del", name]);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::net::TcpListener;

    /// A connection made in a member's namespace leaves from its address, over its link;
    /// with the link down none is made, and with it up again one is.
    #[test]
    fn a_link_taken_down_in_its_namespace_carries_nothing_until_it_is_back() {
        let namespaces = match Namespaces::create(&["t0".to_owned()]) {
            Ok(n) => n,
            Err(e) => {
                eprintln!("skipped: no network namespaces here ({e})");
                return;
            }
        };
        let ns = namespaces
            .member("t0")
            .expect("the member's namespace")
            .clone();
        let listener = TcpListener::bind((ns.host_addr, 0)).expect("a port on the pair");
        let to = listener.local_addr().expect("its address");
        let timeout = Duration::from_millis(500);

        let stream = ns.connect(to, timeout).expect("connects over the link");
        let (_, from) = listener.accept().expect("the router's side accepts");
        assert_eq!(from.ip(), std::net::IpAddr::V4(ns.inside_addr));
        assert_eq!(stream.local_addr().expect("local").ip(), ns.inside_addr);

        ns.set_link(false).expect("link down");
        assert!(
            ns.connect(to, timeout).is_err(),
            "connected over a link that is down"
        );
        ns.set_link(true).expect("link up");
        ns.connect(to, timeout)
            .expect("connects again once the link is up");

        let name = ns.name.clone();
        drop(namespaces);
        let list = Command::new("ip")
            .args(["netns", "list"])
            .output()
            .expect("ip");
        assert!(
            !String::from_utf8_lossy(&list.stdout).contains(&name),
            "{name} left behind"
        );
    }
}
