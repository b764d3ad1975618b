//! Links: a datagram trait and its UDP implementation, and the `--mavlink URL` forms.
//!
//! - `udpout:HOST:PORT` — send to HOST:PORT from an ephemeral local port (replies come
//!   back to it): the ground station calls a companion or SITL.
//! - `udpin:HOST:PORT` — bind HOST:PORT and send to whoever sent last (nothing is sent
//!   before the first datagram arrives): the vehicle or a router calls us.
//! - `serial:DEVICE:BAUD` — a serial port, raw 8N1 ([`crate::serial::SerialLink`]).
//!
//! Sockets are non-blocking: a send that would block is a dropped message, never a
//! stalled tracker.
//!
//! UDP has no connection to lose, so a link survives the vehicle's side going away and
//! coming back by itself: `udpout` sends every message to its address (a vehicle or
//! router that comes up later, or reboots, gets the next one), `udpin` answers whoever
//! sent last (a vehicle back on another port is followed). What a socket cannot survive
//! — its own address gone (a Wi-Fi adapter down, an interface renumbered): the kernel
//! then fails every send or receive — is repaired by reopening it: after such an error
//! the socket is closed and bound again (the same local address for `udpin`, a new
//! ephemeral port for `udpout`), at most once a second, until it works; meanwhile
//! messages are dropped and counted, never waited for.

use crate::MavlinkError;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// How long a failed link waits before the next reopen attempt (serial and UDP).
pub(crate) const REOPEN_PERIOD: Duration = Duration::from_secs(1);

/// A parsed `--mavlink` URL.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LinkUrl {
    /// `udpout:HOST:PORT`.
    UdpOut(SocketAddr),
    /// `udpin:HOST:PORT`.
    UdpIn(SocketAddr),
    /// `serial:DEVICE:BAUD`.
    Serial {
        /// The device, e.g. `/dev/ttyUSB0`.
        device: String,
        /// Baud rate.
        baud: u32,
    },
}

impl LinkUrl {
    /// Parses `udpout:HOST:PORT`, `udpin:HOST:PORT` or `serial:DEVICE:BAUD` (HOST may be
    /// a name, an IPv4 address or a bracketed IPv6 address).
    pub fn parse(url: &str) -> Result<LinkUrl, MavlinkError> {
        let bad = |why: &str| MavlinkError::Url {
            url: url.to_string(),
            why: why.to_string(),
        };
        let (scheme, rest) = url.split_once(':').ok_or_else(|| {
            bad("expected udpout:HOST:PORT, udpin:HOST:PORT or serial:DEVICE:BAUD")
        })?;
        match scheme {
            "udpout" | "udpin" => {
                let (host, port) = rest
                    .rsplit_once(':')
                    .ok_or_else(|| bad("expected HOST:PORT after the scheme"))?;
                if host.is_empty() {
                    return Err(bad("the host is empty"));
                }
                let port: u16 = port
                    .parse()
                    .map_err(|_| bad(&format!("port {port:?} is not a number 0–65535")))?;
                if scheme == "udpout" && port == 0 {
                    return Err(bad("udpout needs a port other than 0"));
                }
                let host = host.trim_start_matches('[').trim_end_matches(']');
                let addr = (host, port)
                    .to_socket_addrs()
                    .map_err(|e| bad(&format!("host {host:?} does not resolve: {e}")))?
                    .next()
                    .ok_or_else(|| bad(&format!("host {host:?} has no address")))?;
                Ok(if scheme == "udpout" {
                    LinkUrl::UdpOut(addr)
                } else {
                    LinkUrl::UdpIn(addr)
                })
            }
            "serial" => {
                let (device, baud) = rest.rsplit_once(':').ok_or_else(|| {
                    bad("expected serial:DEVICE:BAUD, e.g. serial:/dev/ttyUSB0:921600")
                })?;
                if device.is_empty() {
                    return Err(bad("the device is empty"));
                }
                let baud: u32 =
                    baud.parse().ok().filter(|&b| b > 0).ok_or_else(|| {
                        bad(&format!("baud rate {baud:?} is not a positive number"))
                    })?;
                Ok(LinkUrl::Serial {
                    device: device.to_string(),
                    baud,
                })
            }
            other => Err(bad(&format!(
                "unknown scheme {other:?}: expected udpout, udpin or serial"
            ))),
        }
    }
}

/// A datagram link. `send` never blocks (`Ok(false)`: the message was dropped);
/// `recv` returns `Ok(None)` when nothing is waiting.
pub trait Datagram {
    /// Sends one datagram; `Ok(false)` when it was dropped (would block, no peer yet).
    fn send(&mut self, bytes: &[u8]) -> Result<bool, MavlinkError>;
    /// Receives one waiting datagram into `buf`, if any.
    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, MavlinkError>;
}

/// A non-blocking UDP link (`udpout` or `udpin`) that reopens its socket after errors
/// the socket cannot recover from (see the module docs).
#[derive(Debug)]
pub struct UdpLink {
    /// `None` while closed after an error, until the next reopen works.
    socket: Option<UdpSocket>,
    /// Where to bind again: `udpin`'s own address (its port once bound), `udpout`'s
    /// wildcard with an ephemeral port.
    bind: SocketAddr,
    peer: Option<SocketAddr>,
    fixed_peer: bool,
    last_attempt: Option<Instant>,
    reopened: u64,
    failures: u64,
}

impl UdpLink {
    /// Sends to `target` from an ephemeral port on the matching wildcard address.
    pub fn udpout(target: SocketAddr) -> Result<UdpLink, MavlinkError> {
        let local: SocketAddr = if target.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from(([0u16; 8], 0))
        };
        let socket = bind(local)?;
        Ok(Self::with(socket, local, Some(target), true))
    }

    /// Binds `local` and answers whoever sent last.
    pub fn udpin(local: SocketAddr) -> Result<UdpLink, MavlinkError> {
        let socket = bind(local)?;
        // Rebind the port actually bound (`udpin:HOST:0` picks one).
        let bound = socket.local_addr().unwrap_or(local);
        Ok(Self::with(socket, bound, None, false))
    }

    fn with(
        socket: UdpSocket,
        bind: SocketAddr,
        peer: Option<SocketAddr>,
        fixed_peer: bool,
    ) -> UdpLink {
        UdpLink {
            socket: Some(socket),
            bind,
            peer,
            fixed_peer,
            last_attempt: None,
            reopened: 0,
            failures: 0,
        }
    }

    /// The bound local address (the port of `udpin:…:0`).
    pub fn local_addr(&self) -> Result<SocketAddr, MavlinkError> {
        match &self.socket {
            Some(s) => s.local_addr().map_err(|e| io_err("local address", e)),
            None => Err(MavlinkError::Io {
                what: "local address".to_string(),
                message: format!("the socket on {} is closed, reopening", self.bind),
            }),
        }
    }

    /// Where datagrams go (`None` for `udpin` before anything arrived).
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }

    /// Times the socket was reopened after an error.
    pub fn reopened(&self) -> u64 {
        self.reopened
    }

    /// Sends and receives that failed with an error the socket does not recover from
    /// (each closes it for a reopen).
    pub fn failures(&self) -> u64 {
        self.failures
    }

    /// The socket, reopening a closed one when its period has passed.
    fn socket(&mut self) -> Option<&UdpSocket> {
        if self.socket.is_none()
            && self
                .last_attempt
                .is_none_or(|t| t.elapsed() >= REOPEN_PERIOD)
        {
            self.last_attempt = Some(Instant::now());
            if let Ok(s) = bind(self.bind) {
                self.socket = Some(s);
                self.reopened += 1;
            }
        }
        self.socket.as_ref()
    }

    /// Closes the socket after an error it does not recover from; the next reopen
    /// attempt waits a period from now.
    fn fail(&mut self) {
        self.failures += 1;
        self.socket = None;
        self.last_attempt = Some(Instant::now());
    }
}

fn bind(local: SocketAddr) -> Result<UdpSocket, MavlinkError> {
    let socket = UdpSocket::bind(local).map_err(|e| io_err(&format!("bind {local}"), e))?;
    socket
        .set_nonblocking(true)
        .map_err(|e| io_err("set non-blocking", e))?;
    Ok(socket)
}

/// Errors of a send or receive that say nothing is wrong with the socket itself: a full
/// buffer, an interrupted call, and "connection refused" (an earlier datagram's ICMP
/// "port unreachable": the peer is not listening yet).
fn transient(e: &std::io::Error) -> bool {
    use std::io::ErrorKind as K;
    matches!(
        e.kind(),
        K::WouldBlock | K::Interrupted | K::ConnectionRefused
    )
}

fn io_err(what: &str, e: std::io::Error) -> MavlinkError {
    MavlinkError::Io {
        what: what.to_string(),
        message: e.to_string(),
    }
}

impl Datagram for UdpLink {
    fn send(&mut self, bytes: &[u8]) -> Result<bool, MavlinkError> {
        let Some(peer) = self.peer else {
            return Ok(false);
        };
        let Some(socket) = self.socket() else {
            return Ok(false);
        };
        match socket.send_to(bytes, peer) {
            Ok(_) => Ok(true),
            // A full buffer, a peer not listening yet: the message is dropped, the
            // tracker goes on.
            Err(e) if transient(&e) => Ok(false),
            // The socket's own address is gone, the network is down or unreachable:
            // dropped too, and the socket is reopened.
            Err(_) => {
                self.fail();
                Ok(false)
            }
        }
    }

    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, MavlinkError> {
        loop {
            let Some(socket) = self.socket() else {
                return Ok(None);
            };
            match socket.recv_from(buf) {
                Ok((n, from)) => {
                    if !self.fixed_peer {
                        self.peer = Some(from);
                    }
                    return Ok(Some(n));
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                // Linux reports an earlier send's ICMP "port unreachable" here: not data.
                Err(e) if transient(&e) => continue,
                Err(e) => {
                    self.fail();
                    return Err(io_err("receive (reopening the socket)", e));
                }
            }
        }
    }
}

/// Any link a `--mavlink` URL names.
#[derive(Debug)]
pub enum Link {
    /// `udpout:` or `udpin:`.
    Udp(UdpLink),
    /// `serial:`.
    Serial(crate::serial::SerialLink),
}

impl Link {
    /// Times the socket or device was reopened after an error.
    pub fn reopened(&self) -> u64 {
        match self {
            Link::Udp(l) => l.reopened(),
            Link::Serial(l) => l.reopened(),
        }
    }
}

impl Datagram for Link {
    fn send(&mut self, bytes: &[u8]) -> Result<bool, MavlinkError> {
        match self {
            Link::Udp(l) => l.send(bytes),
            Link::Serial(l) => l.send(bytes),
        }
    }
    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, MavlinkError> {
        match self {
            Link::Udp(l) => l.recv(buf),
            Link::Serial(l) => l.recv(buf),
        }
    }
}

/// Opens the link a URL names.
///
/// # Errors
/// A socket that cannot be bound, or a serial device that cannot be opened or set up
/// (missing, busy, not a terminal, a baud rate the system lacks), named in the message.
pub fn open(url: &LinkUrl) -> Result<Link, MavlinkError> {
    Ok(match url {
        LinkUrl::UdpOut(addr) => Link::Udp(UdpLink::udpout(*addr)?),
        LinkUrl::UdpIn(addr) => Link::Udp(UdpLink::udpin(*addr)?),
        LinkUrl::Serial { device, baud } => {
            Link::Serial(crate::serial::SerialLink::open(device, *baud)?)
        }
    })
}
