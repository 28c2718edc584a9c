//! The byte links MAVLink runs over: a serial port (the Pixhawk's TELEM2 on a BBB UART, or a
//! pseudo-terminal), UDP (SITL, a ground station), and a scripted fake for tests.

use crate::rangefinder::tty::Tty;
use std::io::{self, Read, Write};
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::path::PathBuf;
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A byte link. `recv` waits at most the link's short timeout and returns `Ok(0)` when nothing came,
/// so the reading thread can send its requests on time.
pub trait Link: Send {
    /// Reads what has arrived into `buf`; `Ok(0)` after the timeout with nothing.
    ///
    /// # Errors
    /// The link failed or closed (the device was unplugged, the peer went away for good).
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize>;

    /// Sends one frame.
    ///
    /// # Errors
    /// The link failed or the line is blocked beyond its timeout.
    fn send(&mut self, frame: &[u8]) -> io::Result<()>;
}

/// Where the autopilot is, as the user writes it: a device path, `udp:HOST:PORT` (send to it, as a
/// ground station does to SITL) or `udpin:ADDR:PORT` (listen, answer whoever spoke last).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Endpoint {
    /// A serial device or pseudo-terminal, at a baud rate.
    Serial {
        /// Its path.
        path: PathBuf,
        /// Baud rate.
        baud: u32,
    },
    /// UDP to a peer.
    UdpOut(String),
    /// UDP listening on a local address.
    UdpIn(String),
}

impl Endpoint {
    /// Parses `PATH`, `udp:HOST:PORT` or `udpin:ADDR:PORT`.
    pub fn parse(s: &str, baud: u32) -> Endpoint {
        if let Some(a) = s.strip_prefix("udp:") {
            Endpoint::UdpOut(a.to_string())
        } else if let Some(a) = s.strip_prefix("udpin:") {
            Endpoint::UdpIn(a.to_string())
        } else {
            Endpoint::Serial {
                path: PathBuf::from(s),
                baud,
            }
        }
    }

    /// Opens the link, reads timing out after `timeout`.
    ///
    /// # Errors
    /// The OS error (ENOENT: no such device; EACCES: not in group dialout; an address that does
    /// not resolve or is in use).
    pub fn open(&self, timeout: Duration) -> io::Result<Box<dyn Link>> {
        match self {
            Endpoint::Serial { path, baud } => Ok(Box::new(SerialLink {
                tty: Tty::open(path, *baud, timeout)?,
            })),
            Endpoint::UdpOut(addr) => Ok(Box::new(UdpLink::connect(addr, timeout)?)),
            Endpoint::UdpIn(addr) => Ok(Box::new(UdpLink::listen(addr, timeout)?)),
        }
    }
}

impl std::fmt::Display for Endpoint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Endpoint::Serial { path, baud } => write!(f, "{} at {baud} baud", path.display()),
            Endpoint::UdpOut(a) => write!(f, "udp:{a}"),
            Endpoint::UdpIn(a) => write!(f, "udpin:{a}"),
        }
    }
}

/// A serial line (8N1, raw).
#[derive(Debug)]
pub struct SerialLink {
    tty: Tty,
}

impl Link for SerialLink {
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.tty.read(buf) {
            Err(e) if e.kind() == io::ErrorKind::TimedOut => Ok(0),
            // A pty whose other side is closed reads EIO, as an unplugged USB adapter does.
            r => r,
        }
    }
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        self.tty.write_all(frame)?;
        self.tty.flush()
    }
}

/// UDP: one datagram per frame.
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
    peer: Option<SocketAddr>,
}

impl UdpLink {
    fn connect(addr: &str, timeout: Duration) -> io::Result<Self> {
        let peer = resolve(addr)?;
        let local: SocketAddr = if peer.is_ipv4() {
            "0.0.0.0:0"
        } else {
            "[::]:0"
        }
        .parse()
        .map_err(|_| io::Error::other("local address"))?;
        let socket = UdpSocket::bind(local)?;
        socket.set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        Ok(UdpLink {
            socket,
            peer: Some(peer),
        })
    }

    fn listen(addr: &str, timeout: Duration) -> io::Result<Self> {
        let socket = UdpSocket::bind(resolve(addr)?)?;
        socket.set_read_timeout(Some(timeout.max(Duration::from_millis(1))))?;
        Ok(UdpLink { socket, peer: None })
    }
}

fn resolve(addr: &str) -> io::Result<SocketAddr> {
    addr.to_socket_addrs()?.next().ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::InvalidInput,
            format!("{addr}: no such address"),
        )
    })
}

impl Link for UdpLink {
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        match self.socket.recv_from(buf) {
            Ok((n, from)) => {
                self.peer = Some(from);
                Ok(n)
            }
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                Ok(0)
            }
            // A peer not (yet) listening: ICMP port unreachable surfaces here on Linux. Not fatal.
            Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(0),
            Err(e) => Err(e),
        }
    }
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        match self.peer {
            Some(p) => match self.socket.send_to(frame, p) {
                Ok(_) => Ok(()),
                Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(()),
                Err(e) => Err(e),
            },
            // Listening and nobody has spoken yet: there is no one to send to.
            None => Ok(()),
        }
    }
}

/// What a [`ScriptedLink`] hands out next.
#[derive(Debug)]
pub enum Scripted {
    /// These bytes, as one read.
    Bytes(Vec<u8>),
    /// The link fails with this kind of error (an unplugged device).
    Fail(io::ErrorKind),
}

/// A fake link driven by a test: bytes pushed through [`ScriptedPeer`] arrive as reads, and what
/// the device sends is kept for the test to decode. Silence is simply pushing nothing.
pub struct ScriptedLink {
    rx: Receiver<Scripted>,
    /// What did not fit into the last read.
    rest: Vec<u8>,
    sent: Arc<Mutex<Vec<Vec<u8>>>>,
    timeout: Duration,
}

/// The test's side of a [`ScriptedLink`].
#[derive(Clone)]
pub struct ScriptedPeer {
    tx: Sender<Scripted>,
    sent: Arc<Mutex<Vec<Vec<u8>>>>,
}

impl ScriptedLink {
    /// A fake link whose reads wait up to `timeout`, and its peer.
    pub fn new(timeout: Duration) -> (ScriptedLink, ScriptedPeer) {
        let (tx, rx) = mpsc::channel();
        let sent = Arc::new(Mutex::new(Vec::new()));
        let link = ScriptedLink {
            rx,
            rest: Vec::new(),
            sent: sent.clone(),
            timeout,
        };
        (link, ScriptedPeer { tx, sent })
    }
}

impl ScriptedPeer {
    /// Makes `bytes` arrive as one read.
    pub fn push(&self, bytes: &[u8]) {
        let _ = self.tx.send(Scripted::Bytes(bytes.to_vec()));
    }

    /// Makes the next read fail.
    pub fn fail(&self, kind: io::ErrorKind) {
        let _ = self.tx.send(Scripted::Fail(kind));
    }

    /// The frames the device has sent so far, taken.
    pub fn take_sent(&self) -> Vec<Vec<u8>> {
        std::mem::take(&mut *self.sent.lock().unwrap_or_else(|e| e.into_inner()))
    }
}

impl Link for ScriptedLink {
    fn recv(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        if self.rest.is_empty() {
            match self.rx.recv_timeout(self.timeout) {
                Ok(Scripted::Bytes(b)) => self.rest = b,
                Ok(Scripted::Fail(kind)) => return Err(io::Error::new(kind, "scripted failure")),
                Err(RecvTimeoutError::Timeout) => return Ok(0),
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(io::Error::new(
                        io::ErrorKind::BrokenPipe,
                        "scripted peer gone",
                    ))
                }
            }
        }
        let n = self.rest.len().min(buf.len());
        buf[..n].copy_from_slice(&self.rest[..n]);
        self.rest.drain(..n);
        Ok(n)
    }
    fn send(&mut self, frame: &[u8]) -> io::Result<()> {
        self.sent
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(frame.to_vec());
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_parse() {
        assert_eq!(
            Endpoint::parse("udp:127.0.0.1:14550", 57600),
            Endpoint::UdpOut("127.0.0.1:14550".into())
        );
        assert_eq!(
            Endpoint::parse("udpin:0.0.0.0:14550", 57600),
            Endpoint::UdpIn("0.0.0.0:14550".into())
        );
        assert_eq!(
            Endpoint::parse("/dev/ttyO4", 921_600),
            Endpoint::Serial {
                path: "/dev/ttyO4".into(),
                baud: 921_600
            }
        );
    }

    #[test]
    fn a_missing_device_fails_to_open_with_its_os_error() {
        let e = Endpoint::parse("/nonexistent/ttyX", 57600)
            .open(Duration::from_millis(5))
            .err()
            .unwrap();
        assert_eq!(e.kind(), io::ErrorKind::NotFound);
    }

    #[test]
    fn udp_out_and_in_carry_datagrams_both_ways() {
        let mut server = UdpLink::listen("127.0.0.1:0", Duration::from_millis(200)).unwrap();
        let port = server.socket.local_addr().unwrap().port();
        let mut client =
            UdpLink::connect(&format!("127.0.0.1:{port}"), Duration::from_millis(200)).unwrap();
        client.send(b"hello").unwrap();
        let mut buf = [0u8; 64];
        assert_eq!(server.recv(&mut buf).unwrap(), 5);
        server.send(b"back").unwrap();
        assert_eq!(client.recv(&mut buf).unwrap(), 4);
        assert_eq!(&buf[..4], b"back");
        assert_eq!(client.recv(&mut buf).unwrap(), 0, "nothing more: a timeout");
    }
}
