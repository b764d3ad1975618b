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

use crate::MavlinkError;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};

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

/// A non-blocking UDP link (`udpout` or `udpin`).
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
    fixed_peer: bool,
}

impl UdpLink {
    /// Sends to `target` from an ephemeral port on the matching wildcard address.
    pub fn udpout(target: SocketAddr) -> Result<UdpLink, MavlinkError> {
        let local: SocketAddr = if target.is_ipv4() {
            SocketAddr::from(([0, 0, 0, 0], 0))
        } else {
            SocketAddr::from(([0u16; 8], 0))
        };
        let socket = UdpSocket::bind(local).map_err(|e| io_err(&format!("bind {local}"), e))?;
        Self::with(socket, Some(target), true)
    }

    /// Binds `local` and answers whoever sent last.
    pub fn udpin(local: SocketAddr) -> Result<UdpLink, MavlinkError> {
        let socket = UdpSocket::bind(local).map_err(|e| io_err(&format!("bind {local}"), e))?;
        Self::with(socket, None, false)
    }

    fn with(
        socket: UdpSocket,
        peer: Option<SocketAddr>,
        fixed_peer: bool,
    ) -> Result<UdpLink, MavlinkError> {
        socket
            .set_nonblocking(true)
            .map_err(|e| io_err("set non-blocking", e))?;
        Ok(UdpLink {
            socket,
            peer,
            fixed_peer,
        })
    }

    /// The bound local address (the port of `udpin:…:0`).
    pub fn local_addr(&self) -> Result<SocketAddr, MavlinkError> {
        self.socket
            .local_addr()
            .map_err(|e| io_err("local address", e))
    }

    /// Where datagrams go (`None` for `udpin` before anything arrived).
    pub fn peer(&self) -> Option<SocketAddr> {
        self.peer
    }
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
        match self.socket.send_to(bytes, peer) {
            Ok(_) => Ok(true),
            // A full buffer, a peer not listening yet (ICMP refused), a network down:
            // the message is dropped, the tracker goes on.
            Err(_) => Ok(false),
        }
    }

    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, MavlinkError> {
        loop {
            match self.socket.recv_from(buf) {
                Ok((n, from)) => {
                    if !self.fixed_peer {
                        self.peer = Some(from);
                    }
                    return Ok(Some(n));
                }
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(None),
                // Linux reports an earlier send's ICMP "port unreachable" here: not data.
                Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => continue,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(io_err("receive", e)),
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
