//! Serial links (`serial:DEVICE:BAUD`): a telemetry radio or the flight controller's
//! USB port, raw 8N1 at the given baud rate, non-blocking. A write that would block (or
//! is cut short) drops the message, counted like a UDP drop; the receiving parser
//! resynchronises on the next frame. An unplugged device (read or write error) is
//! closed and reopened at most once a second, with its settings.

use crate::MavlinkError;
use crate::transport::{Datagram, REOPEN_PERIOD};
use std::fs::File;
use std::io::{ErrorKind, Read, Write};
use std::time::Instant;

/// A serial port as a [`Datagram`] link (each `send` is one write of a whole frame;
/// `recv` returns whatever bytes are waiting).
#[derive(Debug)]
pub struct SerialLink {
    device: String,
    baud: u32,
    file: Option<File>,
    last_attempt: Instant,
    reopened: u64,
}

impl SerialLink {
    /// Opens `device` raw at `baud`.
    ///
    /// # Errors
    /// [`MavlinkError::Url`] for a baud rate the system has no constant for;
    /// [`MavlinkError::Io`] when the device cannot be opened or configured (missing,
    /// busy, not a terminal, no permission: the message says which).
    pub fn open(device: &str, baud: u32) -> Result<SerialLink, MavlinkError> {
        speed(baud).ok_or_else(|| MavlinkError::Url {
            url: format!("serial:{device}:{baud}"),
            why: format!("baud rate {baud} is not one the system supports ({SUPPORTED})"),
        })?;
        let file = open_raw(device, baud)?;
        Ok(SerialLink {
            device: device.to_string(),
            baud,
            file: Some(file),
            last_attempt: Instant::now(),
            reopened: 0,
        })
    }

    /// Times the device was reopened after an error.
    pub fn reopened(&self) -> u64 {
        self.reopened
    }

    /// Whether the device is open now.
    pub fn is_open(&self) -> bool {
        self.file.is_some()
    }

    fn file(&mut self) -> Option<&mut File> {
        if self.file.is_none() && self.last_attempt.elapsed() >= REOPEN_PERIOD {
            self.last_attempt = Instant::now();
            if let Ok(f) = open_raw(&self.device, self.baud) {
                self.file = Some(f);
                self.reopened += 1;
            }
        }
        self.file.as_mut()
    }

    fn lost(&mut self) {
        self.file = None;
        self.last_attempt = Instant::now();
    }
}

impl Datagram for SerialLink {
    fn send(&mut self, bytes: &[u8]) -> Result<bool, MavlinkError> {
        let Some(f) = self.file() else {
            return Ok(false);
        };
        match f.write(bytes) {
            Ok(n) => Ok(n == bytes.len()),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                Ok(false)
            }
            Err(_) => {
                self.lost();
                Ok(false)
            }
        }
    }

    fn recv(&mut self, buf: &mut [u8]) -> Result<Option<usize>, MavlinkError> {
        let device = self.device.clone();
        let Some(f) = self.file() else {
            return Ok(None);
        };
        match f.read(buf) {
            Ok(0) => Ok(None),
            Ok(n) => Ok(Some(n)),
            Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::Interrupted) => {
                Ok(None)
            }
            Err(e) => {
                self.lost();
                Err(MavlinkError::Io {
                    what: format!("serial {device}: read (unplugged? reopening)"),
                    message: e.to_string(),
                })
            }
        }
    }
}

const SUPPORTED: &str = "9600, 19200, 38400, 57600, 115200, 230400, 460800, 500000, 576000, \
                         921600, 1000000, 1500000, 2000000, 3000000";

#[cfg(unix)]
fn speed(baud: u32) -> Option<nix::sys::termios::BaudRate> {
    use nix::sys::termios::BaudRate as B;
    Some(match baud {
        9600 => B::B9600,
        19200 => B::B19200,
        38400 => B::B38400,
        57600 => B::B57600,
        115200 => B::B115200,
        230400 => B::B230400,
        460800 => B::B460800,
        500000 => B::B500000,
        576000 => B::B576000,
        921600 => B::B921600,
        1000000 => B::B1000000,
        1500000 => B::B1500000,
        2000000 => B::B2000000,
        3000000 => B::B3000000,
        _ => return None,
    })
}

#[cfg(not(unix))]
fn speed(_baud: u32) -> Option<()> {
    None
}

#[cfg(unix)]
fn open_raw(device: &str, baud: u32) -> Result<File, MavlinkError> {
    use nix::sys::termios::{SetArg, cfmakeraw, cfsetspeed, tcgetattr, tcsetattr};
    use std::os::unix::fs::OpenOptionsExt;
    let io = |what: &str, message: String| MavlinkError::Io {
        what: format!("serial {device}: {what}"),
        message,
    };
    let file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(nix::fcntl::OFlag::O_NOCTTY.bits() | nix::fcntl::OFlag::O_NONBLOCK.bits())
        .open(device)
        .map_err(|e| io("open", e.to_string()))?;
    let mut t = tcgetattr(&file).map_err(|e| io("not a serial port (tcgetattr)", e.to_string()))?;
    cfmakeraw(&mut t);
    let rate = speed(baud).ok_or_else(|| io("baud rate", format!("{baud} is not supported")))?;
    cfsetspeed(&mut t, rate).map_err(|e| io("set the baud rate", e.to_string()))?;
    tcsetattr(&file, SetArg::TCSANOW, &t)
        .map_err(|e| io("configure (tcsetattr)", e.to_string()))?;
    Ok(file)
}

#[cfg(not(unix))]
fn open_raw(device: &str, _baud: u32) -> Result<File, MavlinkError> {
    Err(MavlinkError::Unsupported(format!(
        "serial:{device}: serial links need a Unix system; use a UDP bridge"
    )))
}

#[cfg(all(test, unix))]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)]
    use super::*;
    use std::os::fd::AsFd;

    /// Given a pseudo-terminal standing in for a radio, when frames are sent and the
    /// other end writes, then the bytes pass both ways unchanged.
    #[test]
    fn bytes_pass_both_ways_over_a_pseudo_terminal() {
        let pty = nix::pty::openpty(None, None).unwrap();
        let path = nix::unistd::ttyname(pty.slave.as_fd()).unwrap();
        let mut link = SerialLink::open(path.to_str().unwrap(), 921_600).unwrap();
        let mut master = File::from(pty.master);
        assert!(link.send(b"\xfd\x09hello").unwrap());
        let mut got = [0u8; 64];
        let n = master.read(&mut got).unwrap();
        assert_eq!(&got[..n], b"\xfd\x09hello");
        master.write_all(b"from the vehicle").unwrap();
        let mut buf = [0u8; 64];
        let mut n = None;
        for _ in 0..100 {
            n = link.recv(&mut buf).unwrap();
            if n.is_some() {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(5));
        }
        assert_eq!(&buf[..n.unwrap()], b"from the vehicle");
        // Nothing waiting: None, not an error.
        assert_eq!(link.recv(&mut buf).unwrap(), None);
    }

    #[test]
    fn a_missing_device_or_a_bad_baud_rate_is_a_clear_error() {
        let e = SerialLink::open("/dev/kestrel-no-such-tty", 57_600).unwrap_err();
        assert!(e.to_string().contains("/dev/kestrel-no-such-tty"), "{e}");
        let e = SerialLink::open("/dev/null", 12_345).unwrap_err();
        assert!(e.to_string().contains("12345"), "{e}");
        // A file that is not a terminal.
        let e = SerialLink::open("/dev/null", 57_600).unwrap_err();
        assert!(e.to_string().contains("not a serial port"), "{e}");
    }
}
