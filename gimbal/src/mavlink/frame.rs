//! MAVLink 2 framing over a byte stream that may carry garbage, cut frames and foreign dialects.
//!
//! The `mavlink` crate's readers block until a whole frame has arrived; here the bytes come in
//! whatever pieces the port delivers (a read that timed out mid-frame keeps its part), and every byte
//! that is not part of a valid frame is counted rather than silently dropped. A frame is accepted only
//! when its CRC (with the message's CRC_EXTRA) checks; a frame of a message outside the common dialect
//! (ArduPilot's own, say) cannot be checked and is skipped whole, counted as unknown.

use ::mavlink::dialects::common::MavMessage;
use ::mavlink::{MavHeader, MavlinkVersion, Message};
use serde::Serialize;

/// The MAVLink 2 start byte.
const STX_V2: u8 = 0xFD;
/// STX, length, incompat and compat flags, sequence, system, component, 3 bytes of message id.
const HEADER_LEN: usize = 10;
const CRC_LEN: usize = 2;
const SIGNATURE_LEN: usize = 13;
/// The one incompatibility flag defined by MAVLink 2: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;

/// Counters of what the stream carried.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FrameStats {
    /// Bytes fed in.
    pub bytes: u64,
    /// Frames decoded.
    pub frames: u64,
    /// Bytes outside any valid frame (noise, MAVLink 1, frames whose CRC failed, after resync).
    pub garbage_bytes: u64,
    /// Frames of a known message whose CRC failed.
    pub bad_crc: u64,
    /// Frames of messages outside the dialect, skipped whole.
    pub unknown_messages: u64,
    /// Frames whose CRC checked but whose payload would not decode (an enum value out of range).
    pub bad_payloads: u64,
    /// Frames with incompatibility flags this decoder does not know (MAVLink says: drop them).
    pub unsupported_flags: u64,
}

/// A decoded frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Received {
    /// Sender's system, component and sequence.
    pub header: MavHeader,
    /// The message.
    pub message: MavMessage,
}

/// What one attempt at the front of the buffer found.
enum Step {
    /// Not enough bytes yet.
    NeedMore,
    /// Skip this many bytes (garbage or a rejected frame start).
    Skip(usize),
    /// A whole frame of this length was consumed; true when it was decoded (and pushed).
    Consumed(usize, bool),
}

/// Turns a byte stream into messages. Keeps at most one partial frame between calls.
#[derive(Debug, Default)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    stats: FrameStats,
}

impl FrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        FrameDecoder {
            buf: Vec::with_capacity(2 * (HEADER_LEN + 255 + CRC_LEN + SIGNATURE_LEN)),
            stats: FrameStats::default(),
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// Feeds bytes as they arrived; pushes every message they complete onto `out`.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Received>) {
        self.stats.bytes += bytes.len() as u64;
        self.buf.extend_from_slice(bytes);
        let mut start = 0;
        while start < self.buf.len() {
            match self.step(start, out) {
                Step::NeedMore => break,
                Step::Skip(n) => {
                    self.stats.garbage_bytes += n as u64;
                    start += n;
                }
                Step::Consumed(n, decoded) => {
                    start += n;
                    self.stats.frames += u64::from(decoded);
                }
            }
        }
        self.buf.drain(..start);
    }

    fn step(&mut self, start: usize, out: &mut Vec<Received>) -> Step {
        let rest = &self.buf[start..];
        let Some(at) = rest.iter().position(|&b| b == STX_V2) else {
            return Step::Skip(rest.len());
        };
        if at > 0 {
            return Step::Skip(at);
        }
        if rest.len() < HEADER_LEN {
            return Step::NeedMore;
        }
        let (len, incompat) = (rest[1] as usize, rest[2]);
        if incompat & !IFLAG_SIGNED != 0 {
            self.stats.unsupported_flags += 1;
            return Step::Skip(1);
        }
        let signed = if incompat & IFLAG_SIGNED != 0 {
            SIGNATURE_LEN
        } else {
            0
        };
        let total = HEADER_LEN + len + CRC_LEN + signed;
        if rest.len() < total {
            return Step::NeedMore;
        }
        let frame = &rest[..total];
        let msgid = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
        if MavMessage::default_message_from_id(msgid).is_none() {
            self.stats.unknown_messages += 1;
            return Step::Consumed(total, false);
        }
        let body_end = HEADER_LEN + len;
        let crc = u16::from_le_bytes([frame[body_end], frame[body_end + 1]]);
        if crc != ::mavlink::calculate_crc(&frame[1..body_end], MavMessage::extra_crc(msgid)) {
            self.stats.bad_crc += 1;
            return Step::Skip(1);
        }
        match MavMessage::parse(MavlinkVersion::V2, msgid, &frame[HEADER_LEN..body_end]) {
            Ok(message) => {
                let header = MavHeader {
                    sequence: frame[4],
                    system_id: u32::from(frame[5]),
                    component_id: frame[6],
                };
                out.push(Received { header, message });
                Step::Consumed(total, true)
            }
            Err(_) => {
                self.stats.bad_payloads += 1;
                Step::Consumed(total, false)
            }
        }
    }
}

/// Encodes one message as a MAVLink 2 frame (unsigned) into `out`, replacing its contents.
pub fn encode_into(header: MavHeader, message: &MavMessage, out: &mut Vec<u8>) {
    out.clear();
    // Writing into a Vec cannot fail.
    let _ = ::mavlink::write_v2_msg(out, header, message);
}

#[cfg(test)]
mod tests {
    use super::*;
    use ::mavlink::dialects::common::{ATTITUDE_DATA, TIMESYNC_DATA};

    fn header(sys: u8, seq: u8) -> MavHeader {
        MavHeader {
            system_id: u32::from(sys),
            component_id: 1,
            sequence: seq,
        }
    }

    fn attitude(ms: u32) -> MavMessage {
        MavMessage::ATTITUDE(ATTITUDE_DATA {
            time_boot_ms: ms,
            roll: 0.1,
            pitch: -0.2,
            yaw: 3.0,
            ..Default::default()
        })
    }

    fn frame(m: &MavMessage, seq: u8) -> Vec<u8> {
        let mut v = Vec::new();
        encode_into(header(1, seq), m, &mut v);
        v
    }

    #[test]
    fn a_frame_fed_one_byte_at_a_time_decodes_once() {
        let bytes = frame(&attitude(1234), 7);
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        for b in &bytes {
            d.feed(std::slice::from_ref(b), &mut out);
        }
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].message, attitude(1234));
        assert_eq!(out[0].header.sequence, 7);
        assert_eq!(d.stats().garbage_bytes, 0);
        assert_eq!(d.stats().bytes, bytes.len() as u64);
    }

    #[test]
    fn garbage_around_frames_is_counted_and_the_frames_survive() {
        let mut bytes = vec![0x00, 0xFD, 0x03, 0x55, 0xAA];
        bytes.extend(frame(&attitude(1), 0));
        bytes.extend([0x13, 0x37, 0xFE]);
        bytes.extend(frame(&attitude(2), 1));
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&bytes, &mut out);
        let times: Vec<_> = out
            .iter()
            .map(|r| match &r.message {
                MavMessage::ATTITUDE(a) => a.time_boot_ms,
                _ => 0,
            })
            .collect();
        assert_eq!(times, vec![1, 2]);
        assert!(d.stats().garbage_bytes >= 8, "{:?}", d.stats());
    }

    #[test]
    fn a_corrupted_frame_fails_its_crc_and_the_next_one_decodes() {
        let mut bad = frame(&attitude(5), 0);
        bad[12] ^= 0x40;
        let mut bytes = bad.clone();
        bytes.extend(frame(&attitude(6), 1));
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&bytes, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].message, attitude(6));
        assert_eq!(d.stats().bad_crc, 1);
        assert_eq!(d.stats().garbage_bytes, bad.len() as u64);
    }

    #[test]
    fn an_unknown_message_id_is_skipped_whole() {
        let mut unknown = frame(&attitude(9), 0);
        // ArduPilot's AHRS2 (178) is not in the common dialect.
        unknown[7] = 178;
        let mut bytes = unknown;
        let ts = MavMessage::TIMESYNC(TIMESYNC_DATA {
            tc1: 5,
            ts1: 6,
            ..Default::default()
        });
        bytes.extend(frame(&ts, 1));
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&bytes, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].message, ts);
        assert_eq!(d.stats().unknown_messages, 1);
        assert_eq!(d.stats().garbage_bytes, 0);
    }

    #[test]
    fn unknown_incompatibility_flags_are_refused() {
        let mut f = frame(&attitude(3), 0);
        f[2] = 0x04;
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&f, &mut out);
        assert!(out.is_empty());
        assert_eq!(d.stats().unsupported_flags, 1);
    }

    #[test]
    fn a_partial_frame_waits_for_the_rest() {
        let f = frame(&attitude(4), 0);
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&f[..f.len() - 1], &mut out);
        assert!(out.is_empty());
        d.feed(&f[f.len() - 1..], &mut out);
        assert_eq!(out.len(), 1);
    }
}
