//! The Pixhawk over MAVLink 1 or 2: its heartbeat, its boot clock, its attitude, live.
//!
//! * [`frame`]: MAVLink 1 and 2 framing over a byte stream with garbage in it (the `mavlink` crate's
//!   common dialect decodes the payloads).
//! * [`timesync`]: the Pixhawk's boot clock on the run's monotonic clock, with its uncertainty.
//! * [`link`]: the byte links (serial / pseudo-terminal, UDP) behind one trait, and a scripted fake.
//! * [`device`]: [`Mavlink`], the device: a thread of its own reads the link, answers and sends
//!   TIMESYNC, sends a HEARTBEAT as an onboard computer, and publishes what it sees in a shared slot
//!   that the vision loop reads without waiting on the link.
//! * [`attitude`]: ATTITUDE samples on the Pixhawk clock and their interpolation at a given time.
//! * [`position`]: LOCAL_POSITION_NED samples, the same way (on [`timeline`], the time order and
//!   the search shared by both); [`global`]: GLOBAL_POSITION_INT put in a local frame the same way
//!   when the autopilot sends no LOCAL_POSITION_NED.
//! * [`tlog`] and [`dataflash`]: the logs of a flight, a ground station's `.tlog` and the
//!   autopilot's own `.BIN`, read whole.
//!
//! # Faults
//! Each is counted in [`LinkStatus::faults`] and reported once as a [`LinkEvent`] when it starts:
//! the port absent or failing (reopened every `reopen_ms`), the link silent (no heartbeat for
//! `silence_ms`), garbage bytes and bad frames ([`frame::FrameStats`]), messages from another
//! system id, and a reboot of the autopilot (its boot time jumps back; the clock estimate starts
//! over and attitude samples carry the boot they belong to). None of them blocks the caller.
//!
//! # Troubleshooting
//! * Nothing arrives on a UART: TELEM2 TX goes to the BBB's RX and RX to TX, grounds joined; the
//!   Pixhawk's TELEM ports are 3.3 V like the BBB's. ArduPilot speaks MAVLink on it with
//!   `SERIAL2_PROTOCOL = 2` (MAVLink 2) or `1` (MAVLink 1), `SERIAL2_BAUD` matching `baud`
//!   (921 = 921600). Check the UART's pins
//!   (`config-pin`) and that the user is in group `dialout` (EACCES otherwise).
//! * Bytes but no heartbeat: the baud rate differs (everything counts as garbage).
//! * `version = "2"` against an autopilot that speaks MAVLink 1 only: it hears nothing of ours
//!   (no TIMESYNC answers); leave `version = "auto"`.
//! * Heartbeats but no ATTITUDE: ArduPilot streams on TELEM2 at the `SR2_EXTRA1` rate (Hz).
//! * Wrong system id: `system_id` in the config must be the vehicle's `SYSID_THISMAV` (or 0 to
//!   take the first autopilot heard).

pub mod attitude;
pub mod dataflash;
pub mod device;
pub mod frame;
pub mod global;
pub mod link;
pub mod position;
pub mod target;
pub mod timeline;
pub mod timesync;
pub mod tlog;

pub use ::mavlink::dialects::common as dialect;
pub use ::mavlink::MavHeader;
pub use device::{LinkEvent, LinkStatus, Mavlink, News, Opener};
pub use link::{Endpoint, Link};
pub use timesync::{ClockOffset, OffsetSource};

use serde::{Deserialize, Serialize};

/// The `[mavlink]` settings.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
pub struct MavlinkConfig {
    /// Where the autopilot is: a serial device (`/dev/ttyO4`), `udp:HOST:PORT` or
    /// `udpin:ADDR:PORT`. Empty: no MAVLink link.
    pub port: String,
    /// Serial baud rate (ignored for UDP): 57600, 115200, 230400, 460800, 500000 or 921600.
    pub baud: u32,
    /// The autopilot's system id (`SYSID_THISMAV`); 0 takes the first autopilot whose heartbeat
    /// arrives.
    pub system_id: u8,
    /// The system id balltrack sends with (by convention the vehicle's own).
    pub own_system_id: u8,
    /// Period of the TIMESYNC requests, ms.
    pub timesync_ms: u64,
    /// Period of balltrack's HEARTBEAT, ms.
    pub heartbeat_ms: u64,
    /// The link is silent after this long without a heartbeat from the autopilot, ms.
    pub silence_ms: u64,
    /// How often a port that is absent or failed is tried again, ms.
    pub reopen_ms: u64,
    /// How often `run` sends the ball back (LANDING_TARGET and the relative position), Hz; 0: never.
    pub send_hz: f64,
    /// How `run` sends the ball's relative position: as one DEBUG_VECT or as NAMED_VALUE_FLOATs.
    pub position_as: PositionMessage,
    /// Which Pixhawk time `run` logs as `pixhawk_us` when both are known: the LED's or the link's.
    pub clock_reference: ClockReference,
    /// ATTITUDE samples further apart than this are not interpolated between, ms.
    pub attitude_gap_ms: u32,
    /// The MAVLink version balltrack sends: `"auto"` (the one of the autopilot's heartbeats; 2
    /// until one came), `"1"` or `"2"`. Both are always read.
    pub version: LinkVersion,
    /// The other aircraft's system id, whose GLOBAL_POSITION_INT is the formation's cue; 0: none.
    /// Set from `[cue] system_id`, not in this section.
    #[serde(skip)]
    pub target_system_id: u8,
}

/// Which MAVLink version balltrack sends in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
pub enum LinkVersion {
    /// The autopilot's (from its heartbeats).
    #[serde(rename = "auto")]
    Auto,
    /// MAVLink 1 always.
    #[serde(rename = "1")]
    V1,
    /// MAVLink 2 always.
    #[serde(rename = "2")]
    V2,
}

/// How the ball's relative position goes to the autopilot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PositionMessage {
    /// One DEBUG_VECT (`BALL_VEH` in the vehicle frame, `BALL_BODY` in the body frame).
    DebugVect,
    /// Three NAMED_VALUE_FLOATs (`ball_n`, `ball_e`, `ball_d`, or `ball_bx`, `ball_by`, `ball_bz`).
    NamedValueFloat,
}

/// The Pixhawk time the logs trust when both sources exist.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ClockReference {
    /// The power LED filmed at start-up (the post-processing's reference); the link fills in until then.
    Led,
    /// The link's TIMESYNC estimate, whenever there is one.
    Mavlink,
}

impl Default for MavlinkConfig {
    fn default() -> Self {
        MavlinkConfig {
            port: String::new(),
            baud: 921_600,
            system_id: 1,
            own_system_id: 1,
            timesync_ms: 1000,
            heartbeat_ms: 1000,
            silence_ms: 3000,
            reopen_ms: 1000,
            send_hz: 10.0,
            position_as: PositionMessage::DebugVect,
            clock_reference: ClockReference::Led,
            attitude_gap_ms: 200,
            version: LinkVersion::Auto,
            target_system_id: 0,
        }
    }
}

/// Bad settings.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MavlinkConfigError {
    /// A period of zero (or one too long to be useful).
    #[error("mavlink.{field} = {value} ms: must be between 10 and 60000")]
    Period {
        /// The field.
        field: &'static str,
        /// Its value.
        value: u64,
    },
    /// A send rate that is not a number between 0 and 50 Hz.
    #[error("mavlink.send_hz = {0}: must be between 0 (off) and 50")]
    SendHz(f64),
    /// An interpolation gap of zero.
    #[error("mavlink.attitude_gap_ms = {0}: must be between 1 and 10000")]
    AttitudeGap(u32),
    /// A baud rate the serial line cannot be set to.
    #[error("mavlink.baud = {0}: use 57600, 115200, 230400, 460800, 500000 or 921600")]
    Baud(u32),
    /// The cue's aircraft given the autopilot's own system id.
    #[error(
        "cue.system_id = {0} is the autopilot's own (mavlink.system_id): give the other aircraft's"
    )]
    TargetIsOwn(u8),
}

impl MavlinkConfig {
    /// Checks the settings.
    ///
    /// # Errors
    /// The first bad field.
    pub fn validate(&self) -> Result<(), MavlinkConfigError> {
        for (field, value) in [
            ("timesync_ms", self.timesync_ms),
            ("heartbeat_ms", self.heartbeat_ms),
            ("silence_ms", self.silence_ms),
            ("reopen_ms", self.reopen_ms),
        ] {
            if !(10..=60_000).contains(&value) {
                return Err(MavlinkConfigError::Period { field, value });
            }
        }
        if !(0.0..=50.0).contains(&self.send_hz) {
            return Err(MavlinkConfigError::SendHz(self.send_hz));
        }
        if !(1..=10_000).contains(&self.attitude_gap_ms) {
            return Err(MavlinkConfigError::AttitudeGap(self.attitude_gap_ms));
        }
        if ![57_600, 115_200, 230_400, 460_800, 500_000, 921_600].contains(&self.baud) {
            return Err(MavlinkConfigError::Baud(self.baud));
        }
        if self.target_system_id != 0 && self.target_system_id == self.system_id {
            return Err(MavlinkConfigError::TargetIsOwn(self.target_system_id));
        }
        Ok(())
    }

    /// The endpoint, or `None` when no port is configured.
    pub fn endpoint(&self) -> Option<Endpoint> {
        (!self.port.is_empty()).then(|| Endpoint::parse(&self.port, self.baud))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_defaults_are_valid_and_bad_values_are_named() {
        assert_eq!(MavlinkConfig::default().validate(), Ok(()));
        let c = MavlinkConfig {
            timesync_ms: 0,
            ..Default::default()
        };
        assert_eq!(
            c.validate(),
            Err(MavlinkConfigError::Period {
                field: "timesync_ms",
                value: 0
            })
        );
        let c = MavlinkConfig {
            baud: 9600,
            ..Default::default()
        };
        assert!(c.validate().unwrap_err().to_string().contains("9600"));
    }

    #[test]
    fn no_port_means_no_link() {
        assert_eq!(MavlinkConfig::default().endpoint(), None);
        let c = MavlinkConfig {
            port: "udp:127.0.0.1:14550".into(),
            ..Default::default()
        };
        assert_eq!(
            c.endpoint(),
            Some(Endpoint::UdpOut("127.0.0.1:14550".into()))
        );
    }
}
