//! A ground station's telemetry log (`.tlog`, as MAVProxy, Mission Planner and QGroundControl write
//! it): every MAVLink frame as it arrived, each after the station's receive time (8 bytes,
//! big-endian, µs since the Unix epoch). Frames of either version, checked as on the link.
//!
//! A record whose frame does not start where its time ends (a log cut mid-record, or written by a
//! tool that filtered frames) is resynchronised on: bytes are skipped until a time and a frame
//! start line up again, and counted.

use super::frame::{frame_len, is_frame_start, FrameDecoder, FrameStats, Received};

/// The station's receive time before each frame.
const TIME_LEN: usize = 8;

/// One message of the log.
#[derive(Debug, Clone, PartialEq)]
pub struct TlogMessage {
    /// When the ground station received it, µs since the Unix epoch.
    pub received_unix_us: u64,
    /// The frame, decoded.
    pub frame: Received,
}

/// What a log held.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Tlog {
    /// Its messages, in the order received.
    pub messages: Vec<TlogMessage>,
    /// The frames' counters (bad CRC, messages outside the dialect...).
    pub frames: FrameStats,
    /// Bytes skipped between records to find the next one.
    pub skipped_bytes: u64,
}

/// Reads a `.tlog`'s bytes.
pub fn tlog_from_bytes(bytes: &[u8]) -> Tlog {
    let mut log = Tlog::default();
    let (mut decoder, mut out) = (FrameDecoder::new(), Vec::new());
    let mut at = 0;
    while at + TIME_LEN < bytes.len() {
        let Some(len) = record_len(bytes, at) else {
            log.skipped_bytes += 1;
            at += 1;
            continue;
        };
        let mut time = [0u8; TIME_LEN];
        time.copy_from_slice(&bytes[at..at + TIME_LEN]);
        let received_unix_us = u64::from_be_bytes(time);
        // The frame alone: the decoder holds nothing over into the next record.
        decoder.feed(&bytes[at + TIME_LEN..at + len], &mut out);
        decoder.end_record();
        log.messages.extend(out.drain(..).map(|frame| TlogMessage {
            received_unix_us,
            frame,
        }));
        at += len;
    }
    log.skipped_bytes += (bytes.len() - at) as u64;
    log.frames = decoder.stats();
    log
}

/// The length of the record at `at` (time and frame) when one is there: a frame header after the
/// time, and after the frame the end of the log or the next record's frame. A message outside the
/// dialect (ArduPilot's own) is a record too, though it decodes to nothing.
fn record_len(bytes: &[u8], at: usize) -> Option<usize> {
    let len = TIME_LEN + frame_len(bytes.get(at + TIME_LEN..)?)?;
    let next = at + len;
    // Past the end is the end of the log, or a last record cut short.
    let aligned = bytes
        .get(next + TIME_LEN)
        .is_none_or(|&b| is_frame_start(b));
    (next <= bytes.len() && aligned).then_some(len)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mavlink::frame::encode_into;
    use ::mavlink::dialects::common::{MavMessage, ATTITUDE_DATA};
    use ::mavlink::MavHeader;

    fn record(t_us: u64, version: u8, ms: u32) -> Vec<u8> {
        let m = MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: 0.5,
            ..Default::default()
        });
        let mut frame = Vec::new();
        encode_into(MavHeader::default(), &m, version, &mut frame);
        let mut r = t_us.to_be_bytes().to_vec();
        r.extend(frame);
        r
    }

    fn stamps(log: &Tlog) -> Vec<(u64, u8)> {
        let ms = |m: &MavMessage| match m {
            MavMessage::ATTITUDE(a) => a.time_boot_ms,
            _ => 0,
        };
        let each = log.messages.iter();
        each.map(|m| (m.received_unix_us, ms(&m.frame.message) as u8))
            .collect()
    }

    #[test]
    fn records_of_either_version_come_back_with_their_times() {
        let mut bytes = record(1_420_070_400_000_000, 1, 10);
        bytes.extend(record(1_420_070_400_040_000, 2, 50));
        let log = tlog_from_bytes(&bytes);
        assert_eq!(
            stamps(&log),
            vec![(1_420_070_400_000_000, 10), (1_420_070_400_040_000, 50)]
        );
        assert_eq!((log.frames.frames_v1, log.frames.frames_v2), (1, 1));
        assert_eq!(log.skipped_bytes, 0);
    }

    #[test]
    fn a_cut_record_is_skipped_and_the_log_resynchronises_after_it() {
        let first = record(1000, 1, 1);
        let mut bytes = first[..first.len() - 5].to_vec();
        bytes.extend(record(2000, 1, 2));
        bytes.extend(record(3000, 1, 3));
        bytes.extend(&record(4000, 1, 4)[..12]);
        let log = tlog_from_bytes(&bytes);
        let got = stamps(&log);
        assert_eq!(&got[got.len() - 2..], &[(2000, 2), (3000, 3)], "{got:?}");
        assert!(log.skipped_bytes >= 12, "{log:?}");
    }

    #[test]
    fn a_record_of_a_message_outside_the_dialect_is_counted_as_such() {
        // ArduPilot's AHRS (id 163, 28 bytes), its CRC not checkable here.
        let mut bytes = 500u64.to_be_bytes().to_vec();
        bytes.extend([0xFE, 28, 0, 1, 1, 163]);
        bytes.extend([0x5A; 28 + 2]);
        bytes.extend(record(600, 1, 6));
        bytes.extend(500u64.to_be_bytes());
        bytes.extend([0xFE, 28, 0, 1, 1, 163]);
        bytes.extend([0x5A; 28 + 2]);
        let log = tlog_from_bytes(&bytes);
        assert_eq!(stamps(&log), vec![(600, 6)]);
        assert_eq!(log.frames.unknown_messages, 2, "{log:?}");
        assert_eq!((log.skipped_bytes, log.frames.garbage_bytes), (0, 0));
    }
}
