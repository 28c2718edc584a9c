//! The UNI-T UT390B laser rangefinder on a UART (BeagleBone UART1, P9_24/P9_26, 115200 8N1).
//!
//! * [`protocol`]: the pure packet parser and command encoder.
//! * [`Ut390b`]: the driver, generic over the port (a real serial port, a pseudo-terminal, anything
//!   `Read + Write`): non-blocking trigger and poll so the vision loop never waits on the laser, each
//!   reading stamped on the monotonic clock when its last byte arrived less its transmission time,
//!   timeouts and retries.
//! * [`sim`]: a UT390B simulator on a pseudo-terminal, with realistic timing and fault modes; the real
//!   driver runs against it in every test.
//!
//! # Troubleshooting
//! * Nothing arrives: the meter must be switched on (serial cannot power it up) and wired TX to RX; its
//!   logic is 2.7 V, so use a level shifter on the BBB's 3.3 V TX. Check `config-pin P9_24 uart` and
//!   `config-pin P9_26 uart` (or the BB-UART1 overlay), and that the user is in group `dialout`.
//! * Text but no distances: some firmware prints no framed packets; balltrack only trusts framed,
//!   checksummed packets.

pub mod protocol;
pub mod sim;
pub mod tty;

use crate::clock::Timestamp;
use protocol::{Command, Event, Parser};
use serde::Serialize;
use std::io::{ErrorKind, Read, Write};
use std::time::Duration;

/// Bits on the wire per byte at 8N1.
const BITS_PER_BYTE: u64 = 10;

/// One outcome of a shot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Reading {
    /// A verified distance.
    Distance {
        /// Monotonic time of the measurement, µs (last byte's arrival less the transmission time).
        t_us: u64,
        /// Millimetres.
        distance_mm: u32,
        /// Rapid-fire index, if any.
        index: Option<u16>,
    },
    /// The shot failed: out of range.
    OutOfRange {
        /// Monotonic time, µs.
        t_us: u64,
    },
    /// The shot failed: weak signal or the device shook.
    WeakSignal {
        /// Monotonic time, µs.
        t_us: u64,
    },
    /// No reply within the timeout (after the retries).
    Timeout {
        /// Monotonic time, µs.
        t_us: u64,
    },
}

/// Counters of what the line carried.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct LineStats {
    /// Bytes read.
    pub bytes: u64,
    /// Framed packets rejected (bad checksum, length or cut by garbage).
    pub bad_frames: u64,
    /// Shots that timed out (each retry counts).
    pub timeouts: u64,
    /// Verified distances.
    pub distances: u64,
}

/// Errors of the port itself (a reading that failed is a [`Reading`], not an error).
#[derive(Debug, thiserror::Error)]
pub enum LaserError {
    /// The port failed or closed.
    #[error("rangefinder port: {0}")]
    Port(#[from] std::io::Error),
}

/// Driver settings.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct LaserConfig {
    /// Time to wait for a single shot's reply, ms.
    pub shot_timeout_ms: u64,
    /// Extra attempts after a timeout.
    pub retries: u32,
    /// Baud rate (for the transmission-time correction).
    pub baud: u32,
    /// Trigger shots only while the gimbal reports the laser on target ([`Ut390b::trigger_when`]).
    pub gate_on_target: bool,
}

impl Default for LaserConfig {
    fn default() -> Self {
        LaserConfig {
            shot_timeout_ms: 2500,
            retries: 1,
            baud: 115_200,
            gate_on_target: true,
        }
    }
}

/// The UT390B driver over a port.
pub struct Ut390b<P: Read + Write> {
    port: P,
    cfg: LaserConfig,
    parser: Parser,
    events: Vec<Event>,
    buf: [u8; 256],
    pending: Option<(Timestamp, u32)>,
    rapid: bool,
    stats: LineStats,
}

impl<P: Read + Write> Ut390b<P> {
    /// A driver on an open port. The port should return promptly from `read` when no data is waiting
    /// (a short timeout, or non-blocking).
    pub fn new(port: P, cfg: LaserConfig) -> Self {
        Ut390b {
            port,
            cfg,
            parser: Parser::new(),
            events: Vec::new(),
            buf: [0; 256],
            pending: None,
            rapid: false,
            stats: LineStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> LineStats {
        self.stats
    }

    /// Whether a single shot is awaiting its reply.
    pub fn busy(&self) -> bool {
        self.pending.is_some()
    }

    /// Sends a command.
    ///
    /// # Errors
    /// The port's error.
    pub fn send(&mut self, c: Command) -> Result<(), LaserError> {
        self.port.write_all(c.bytes())?;
        self.port.flush()?;
        match c {
            Command::RapidStart => self.rapid = true,
            Command::RapidStop => self.rapid = false,
            _ => {}
        }
        Ok(())
    }

    /// Triggers a single shot unless one is already awaited; returns at once.
    ///
    /// # Errors
    /// The port's error.
    pub fn trigger(&mut self, now: Timestamp) -> Result<bool, LaserError> {
        if self.pending.is_some() {
            return Ok(false);
        }
        self.send(Command::SingleShot)?;
        self.pending = Some((now, 0));
        Ok(true)
    }

    /// Triggers a shot if none is awaited and, when gating is on, only if `on_target` (the gimbal's
    /// on-target flag for the current frame): a shot taken off target measures the background.
    ///
    /// # Errors
    /// The port's error.
    pub fn trigger_when(&mut self, now: Timestamp, on_target: bool) -> Result<bool, LaserError> {
        if self.cfg.gate_on_target && !on_target {
            return Ok(false);
        }
        self.trigger(now)
    }

    /// Reads what has arrived and returns the readings it completes; also reports a timed-out shot
    /// (after retrying it). Never blocks longer than the port's read timeout.
    ///
    /// # Errors
    /// [`LaserError::Port`] when the port fails or closes; readings already parsed are returned
    /// by the earlier calls, nothing is lost.
    pub fn poll(&mut self, now: Timestamp) -> Result<Vec<Reading>, LaserError> {
        let mut out = Vec::new();
        loop {
            match self.port.read(&mut self.buf) {
                Ok(0) => break,
                Ok(n) => {
                    self.stats.bytes += n as u64;
                    self.events.clear();
                    let (buf, events) = (&self.buf[..n], &mut self.events);
                    self.parser.feed(buf, events);
                    let evs = std::mem::take(&mut self.events);
                    for e in &evs {
                        self.on_event(e, now, &mut out);
                    }
                    self.events = evs;
                    if n < self.buf.len() {
                        break;
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
                    ) =>
                {
                    break
                }
                Err(e) => return Err(e.into()),
            }
        }
        if let Some((since, tries)) = self.pending {
            if now.saturating_since(since) >= Duration::from_millis(self.cfg.shot_timeout_ms) {
                self.stats.timeouts += 1;
                if tries < self.cfg.retries {
                    self.send(Command::SingleShot)?;
                    self.pending = Some((now, tries + 1));
                } else {
                    self.pending = None;
                    out.push(Reading::Timeout {
                        t_us: now.as_micros(),
                    });
                }
            }
        }
        Ok(out)
    }

    fn on_event(&mut self, e: &Event, now: Timestamp, out: &mut Vec<Reading>) {
        let t = |bytes: usize| {
            let tx_us = bytes as u64 * BITS_PER_BYTE * 1_000_000 / self.cfg.baud.max(1) as u64;
            now.as_micros().saturating_sub(tx_us)
        };
        match e {
            Event::Distance { mm, index, bytes } => {
                self.stats.distances += 1;
                if index.is_none() {
                    self.pending = None;
                }
                out.push(Reading::Distance {
                    t_us: t(*bytes),
                    distance_mm: *mm,
                    index: *index,
                });
            }
            Event::OutOfRange => {
                self.pending = None;
                out.push(Reading::OutOfRange { t_us: t(0) });
            }
            Event::WeakSignal => {
                self.pending = None;
                out.push(Reading::WeakSignal { t_us: t(0) });
            }
            Event::BadFrame => self.stats.bad_frames += 1,
            Event::Ack | Event::Rejected | Event::OtherPacket(_) => {}
        }
    }
}

/// A serial port that could not be opened.
#[derive(Debug, thiserror::Error)]
#[error("cannot open rangefinder port {path} ({hint})")]
pub struct OpenPortError {
    /// The device.
    pub path: std::path::PathBuf,
    /// What to check, for this kind of device (see [`port_hint`]).
    pub hint: &'static str,
    /// The OS error.
    pub source: std::io::Error,
}

/// Opens a serial device (or pseudo-terminal) at 115200 8N1 with a short read timeout.
///
/// # Errors
/// [`OpenPortError`]: the port's error, naming the path and the usual fixes.
pub fn open_port(path: &str) -> Result<tty::Tty, OpenPortError> {
    let p = std::path::Path::new(path);
    tty::Tty::open(p, 115_200, Duration::from_millis(20)).map_err(|source| OpenPortError {
        path: p.into(),
        hint: port_hint(p),
        source,
    })
}

/// What to check when a port does not open. Only the SoC's own UARTs (`/dev/ttyS*`, `/dev/ttyO*`)
/// are muxed with `config-pin`; a pseudo-terminal lives only as long as the program holding its
/// other end; a USB adapter must be plugged in.
pub fn port_hint(path: &std::path::Path) -> &'static str {
    let name = path.to_string_lossy();
    if name.starts_with("/dev/ttyS") || name.starts_with("/dev/ttyO") {
        "is the user in group dialout? is UART1 enabled with config-pin P9_24 uart / P9_26 uart?"
    } else if name.starts_with("/dev/pts/") {
        "a pseudo-terminal exists only while the program holding its other end runs: is it still running? `balltrack laser-sim` prints the path to use at each start"
    } else {
        "is the device plugged in and named right (ls /dev/ttyUSB* /dev/ttyACM*)? is the user in group dialout?"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A port that records what is written and reads from a script.
    struct ScriptPort {
        written: Vec<u8>,
        input: std::collections::VecDeque<u8>,
    }

    impl Read for ScriptPort {
        fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
            let n = buf.len().min(self.input.len());
            for b in buf.iter_mut().take(n) {
                *b = self.input.pop_front().unwrap_or(0);
            }
            Ok(n)
        }
    }

    impl Write for ScriptPort {
        fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
            self.written.extend_from_slice(b);
            Ok(b.len())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Ok(())
        }
    }

    #[test]
    fn only_a_uart_that_does_not_open_gets_the_config_pin_hint() {
        let e = open_port("/dev/pts/98765").unwrap_err();
        let msg = e.to_string();
        assert!(!msg.contains("config-pin"), "{msg}");
        assert!(msg.contains("pseudo-terminal"), "{msg}");
        assert_eq!(e.source.kind(), ErrorKind::NotFound);
        let usb = port_hint(std::path::Path::new("/dev/ttyUSB0"));
        assert!(
            !usb.contains("config-pin") && usb.contains("plugged in"),
            "{usb}"
        );
        for uart in ["/dev/ttyS1", "/dev/ttyO1"] {
            let hint = port_hint(std::path::Path::new(uart));
            assert!(hint.contains("config-pin P9_24 uart"), "{uart}: {hint}");
        }
    }

    #[test]
    fn gated_shots_fire_only_on_target_and_never_twice() {
        let port = ScriptPort {
            written: Vec::new(),
            input: Default::default(),
        };
        let mut d = Ut390b::new(port, LaserConfig::default());
        assert!(!d.trigger_when(Timestamp::ZERO, false).unwrap());
        assert!(d.port.written.is_empty());
        assert!(d.trigger_when(Timestamp::ZERO, true).unwrap());
        assert!(
            !d.trigger_when(Timestamp::from_micros(10_000), true)
                .unwrap(),
            "one shot at a time"
        );
        assert_eq!(d.port.written, b"*00004#");
    }

    #[test]
    fn the_timestamp_is_the_arrival_less_the_transmission_time() {
        let pk = protocol::distance_packet(2500);
        let port = ScriptPort {
            written: Vec::new(),
            input: pk.iter().copied().collect(),
        };
        let mut d = Ut390b::new(port, LaserConfig::default());
        d.trigger(Timestamp::ZERO).unwrap();
        let r = d.poll(Timestamp::from_micros(1_000_000)).unwrap();
        // 18 bytes at 115200 8N1 = 1562 us.
        assert_eq!(
            r,
            vec![Reading::Distance {
                t_us: 1_000_000 - 1562,
                distance_mm: 2500,
                index: None
            }]
        );
        assert!(!d.busy());
    }
}
