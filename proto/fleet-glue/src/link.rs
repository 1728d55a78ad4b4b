//! The zenoh link protocols this project builds in, named once: what an endpoint's link is,
//! whether it needs certificates, and which kind of port it listens on.

use std::fmt;

/// A zenoh link protocol built into every fleet binary.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Link {
    /// TCP, in clear.
    Tcp,
    /// TLS 1.3 inside QUIC, over UDP: what `fleet-credentials --tls` generates.
    Quic,
    /// TLS over TCP. zenoh 1.10's tls/ link reads and writes one TLS connection from two
    /// threads without a lock (eclipse-zenoh/zenoh#2557): for networks that do not pass UDP.
    Tls,
}

impl Link {
    /// Every link built in.
    pub const ALL: [Link; 3] = [Link::Tcp, Link::Quic, Link::Tls];

    /// The name an endpoint starts with, before its `/`.
    pub const fn name(self) -> &'static str {
        match self {
            Link::Tcp => "tcp",
            Link::Quic => "quic",
            Link::Tls => "tls",
        }
    }

    /// The link named `name` (`tcp`, `quic`, `tls`).
    pub fn named(name: &str) -> Option<Link> {
        Link::ALL.into_iter().find(|l| l.name() == name)
    }

    /// The link of `endpoint` (`proto/host:port...`), if it is one of ours.
    pub fn of(endpoint: &str) -> Option<Link> {
        Link::named(endpoint.split_once('/')?.0)
    }

    /// Whether the link carries TLS and so needs certificates.
    pub const fn encrypted(self) -> bool {
        matches!(self, Link::Quic | Link::Tls)
    }

    /// Whether it listens on a UDP port rather than a TCP one.
    pub const fn over_udp(self) -> bool {
        matches!(self, Link::Quic)
    }

    /// `name/host_port`.
    pub fn endpoint(self, host_port: &str) -> String {
        format!("{}/{host_port}", self.name())
    }
}

impl fmt::Display for Link {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_endpoint_names_its_link() {
        assert_eq!(Link::of("tcp/127.0.0.1:7447"), Some(Link::Tcp));
        assert_eq!(Link::of("quic/[::1]:7447?iface=eth0"), Some(Link::Quic));
        assert_eq!(Link::of("tls/router.local:7447"), Some(Link::Tls));
        for not_ours in [
            "udp/127.0.0.1:7447",
            "tcp",
            "",
            "tcp:127.0.0.1:7447",
            "TCP/h:1",
        ] {
            assert_eq!(Link::of(not_ours), None, "{not_ours}");
        }
    }

    #[test]
    fn names_round_trip_and_only_tls_links_need_certificates() {
        for link in Link::ALL {
            assert_eq!(Link::named(link.name()), Some(link));
            assert_eq!(Link::of(&link.endpoint("h:1")), Some(link));
            assert_eq!(link.to_string(), link.name());
        }
        let encrypted: Vec<_> = Link::ALL.into_iter().filter(|l| l.encrypted()).collect();
        assert_eq!(encrypted, [Link::Quic, Link::Tls]);
        let udp: Vec<_> = Link::ALL.into_iter().filter(|l| l.over_udp()).collect();
        assert_eq!(udp, [Link::Quic]);
    }
}
