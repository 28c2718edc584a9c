//! MAVLink 1 and 2 framing over a byte stream that may carry garbage, cut frames and foreign
//! dialects.
//!
//! The `mavlink` crate's readers block until a whole frame has arrived; here the bytes come in
//! whatever pieces the port delivers (a read that timed out mid-frame keeps its part), and every byte
//! that is not part of a valid frame is counted rather than silently dropped. Both frame kinds are
//! taken: MAVLink 1 (start byte 0xFE, an 8-bit message id, the payload at exactly the message's
//! base length) and MAVLink 2 (0xFD, a 24-bit id, trailing zeros cut, optionally signed). A frame is
//! accepted only when its CRC (with the message's CRC_EXTRA) checks; a frame of a message outside
//! the common dialect (ArduPilot's own, say) cannot be checked and is skipped whole, counted as
//! unknown. A signed MAVLink 2 frame is decoded and flagged: its signature is not checked (no key
//! is configured), so nothing it carries is more trusted than an unsigned frame.

use ::mavlink::dialects::common::MavMessage;
use ::mavlink::{MavHeader, MavlinkVersion, Message};
use serde::Serialize;

/// The MAVLink 1 start byte.
const STX_V1: u8 = 0xFE;
/// The MAVLink 2 start byte.
const STX_V2: u8 = 0xFD;
/// MAVLink 1: STX, length, sequence, system, component, 1 byte of message id.
const HEADER_V1: usize = 6;
/// MAVLink 2: STX, length, incompat and compat flags, sequence, system, component, 3 bytes of id.
const HEADER_V2: usize = 10;
const CRC_LEN: usize = 2;
const SIGNATURE_LEN: usize = 13;
/// The one incompatibility flag defined by MAVLink 2: the frame is signed.
const IFLAG_SIGNED: u8 = 0x01;
/// The longest payload a message can have.
const MAX_PAYLOAD: usize = 255;

/// Counters of what the stream carried.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct FrameStats {
    /// Bytes fed in.
    pub bytes: u64,
    /// Frames decoded.
    pub frames: u64,
    /// Of them, MAVLink 1 frames.
    pub frames_v1: u64,
    /// Of them, MAVLink 2 frames.
    pub frames_v2: u64,
    /// Of the MAVLink 2 frames, signed ones (decoded, their signature not checked: not trusted).
    pub signed_unverified: u64,
    /// Bytes outside any valid frame (noise, frames whose CRC failed, after resync).
    pub garbage_bytes: u64,
    /// Frames of a known message whose CRC failed.
    pub bad_crc: u64,
    /// MAVLink 1 frames of a known message whose length is not the message's.
    pub bad_length: u64,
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
    /// The frame's MAVLink version, 1 or 2.
    pub version: u8,
    /// A signed MAVLink 2 frame (its signature unchecked).
    pub signed: bool,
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

/// The parts of a frame that differ between the versions.
struct Layout {
    version: u8,
    header_len: usize,
    total: usize,
    msgid: u32,
    signed: bool,
    /// Offsets of sequence, system, component.
    ids: [usize; 3],
}

/// Turns a byte stream into messages. Keeps at most one partial frame between calls.
#[derive(Debug)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    stats: FrameStats,
    /// The MAVLink 1 payload length of each message id below 256, learnt on first use (0: not yet).
    v1_len: [u16; 256],
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// An empty decoder.
    pub fn new() -> Self {
        FrameDecoder {
            buf: Vec::with_capacity(2 * (HEADER_V2 + MAX_PAYLOAD + CRC_LEN + SIGNATURE_LEN)),
            stats: FrameStats::default(),
            v1_len: [0; 256],
        }
    }

    /// Counters so far.
    pub fn stats(&self) -> FrameStats {
        self.stats
    }

    /// The bytes fed so far end where a frame ends (a record of a log): a frame of a message
    /// outside the dialect, held until the next frame's start vouches for its length, is taken
    /// whole; anything else held is garbage.
    pub fn end_record(&mut self) {
        let whole_unknown = layout(&self.buf).is_ok_and(|l| {
            l.total == self.buf.len() && MavMessage::default_message_from_id(l.msgid).is_none()
        });
        if whole_unknown {
            self.stats.unknown_messages += 1;
        } else {
            self.stats.garbage_bytes += self.buf.len() as u64;
        }
        self.buf.clear();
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

    /// The base (MAVLink 1) payload length of a known message id below 256.
    fn v1_len(&mut self, msgid: u32) -> Option<usize> {
        let i = usize::try_from(msgid).ok().filter(|&i| i < 256)?;
        if self.v1_len[i] == 0 {
            let m = MavMessage::default_message_from_id(msgid)?;
            let mut payload = [0u8; MAX_PAYLOAD];
            self.v1_len[i] = m.ser(MavlinkVersion::V1, &mut payload) as u16;
        }
        Some(usize::from(self.v1_len[i]))
    }

    fn step(&mut self, start: usize, out: &mut Vec<Received>) -> Step {
        let l = match layout(&self.buf[start..]) {
            Ok(l) => l,
            Err(Step::Skip(1)) if self.buf[start] == STX_V2 => {
                self.stats.unsupported_flags += 1;
                return Step::Skip(1);
            }
            Err(s) => return s,
        };
        let len = usize::from(self.buf[start + 1]);
        let known = MavMessage::default_message_from_id(l.msgid).is_some();
        // Refused at its header, without waiting for a body that may be the next frames.
        if known && l.version == 1 && self.v1_len(l.msgid) != Some(len) {
            self.stats.bad_length += 1;
            return Step::Skip(1);
        }
        if self.buf.len() - start < l.total {
            return Step::NeedMore;
        }
        if !known {
            // Its CRC cannot be checked: taken for a frame only when another frame starts right
            // after it, so a start byte in noise does not swallow real frames.
            match self.buf.get(start + l.total) {
                None => return Step::NeedMore,
                Some(&b) if b != STX_V1 && b != STX_V2 => return Step::Skip(1),
                Some(_) => {}
            }
            self.stats.unknown_messages += 1;
            return Step::Consumed(l.total, false);
        }
        self.check_and_decode(&l, start, out)
    }

    /// The whole frame `l` at `start`: its CRC checked, its payload decoded into `out`.
    fn check_and_decode(&mut self, l: &Layout, start: usize, out: &mut Vec<Received>) -> Step {
        let frame = &self.buf[start..start + l.total];
        let body_end = l.header_len + usize::from(frame[1]);
        let crc = u16::from_le_bytes([frame[body_end], frame[body_end + 1]]);
        if crc != ::mavlink::calculate_crc(&frame[1..body_end], MavMessage::extra_crc(l.msgid)) {
            self.stats.bad_crc += 1;
            return Step::Skip(1);
        }
        let version = if l.version == 1 {
            MavlinkVersion::V1
        } else {
            MavlinkVersion::V2
        };
        let Ok(message) = MavMessage::parse(version, l.msgid, &frame[l.header_len..body_end])
        else {
            self.stats.bad_payloads += 1;
            return Step::Consumed(l.total, false);
        };
        let [sequence, sys, component_id] = l.ids.map(|i| frame[i]);
        out.push(Received {
            header: MavHeader {
                sequence,
                system_id: u32::from(sys),
                component_id,
            },
            message,
            version: l.version,
            signed: l.signed,
        });
        let s = &mut self.stats;
        if l.version == 1 {
            s.frames_v1 += 1;
        } else {
            s.frames_v2 += 1;
        }
        s.signed_unverified += u64::from(l.signed);
        Step::Consumed(l.total, true)
    }
}

/// A byte that starts a frame of either version.
pub fn is_frame_start(b: u8) -> bool {
    b == STX_V1 || b == STX_V2
}

/// The length of the frame that starts `rest` (from its header alone, of either version), or
/// `None` when `rest` does not start with a whole header of a frame this decoder reads.
pub fn frame_len(rest: &[u8]) -> Option<usize> {
    layout(rest).ok().map(|l| l.total)
}

/// Where the frame at the front of `rest` ends and what it is; `Err` with the step to take when
/// there is none there (`Skip(1)` on a MAVLink 2 start: incompatibility flags not known).
fn layout(rest: &[u8]) -> Result<Layout, Step> {
    let Some(at) = rest.iter().position(|&b| b == STX_V2 || b == STX_V1) else {
        return Err(Step::Skip(rest.len()));
    };
    if at > 0 {
        return Err(Step::Skip(at));
    }
    if rest[0] == STX_V1 {
        if rest.len() < HEADER_V1 {
            return Err(Step::NeedMore);
        }
        return Ok(Layout {
            version: 1,
            header_len: HEADER_V1,
            total: HEADER_V1 + rest[1] as usize + CRC_LEN,
            msgid: u32::from(rest[5]),
            signed: false,
            ids: [2, 3, 4],
        });
    }
    if rest.len() < HEADER_V2 {
        return Err(Step::NeedMore);
    }
    let (len, incompat) = (rest[1] as usize, rest[2]);
    if incompat & !IFLAG_SIGNED != 0 {
        return Err(Step::Skip(1));
    }
    let signed = incompat & IFLAG_SIGNED != 0;
    Ok(Layout {
        version: 2,
        header_len: HEADER_V2,
        total: HEADER_V2 + len + CRC_LEN + if signed { SIGNATURE_LEN } else { 0 },
        msgid: u32::from_le_bytes([rest[7], rest[8], rest[9], 0]),
        signed,
        ids: [4, 5, 6],
    })
}

/// A message balltrack cannot send in MAVLink 1 as it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NeedsV2 {
    /// Its id is over 255: not sent at all.
    MessageId(u32),
    /// Its extension fields are set: sent without them (MAVLink 1 has none).
    Extensions(u32),
}

/// Encodes one message as an unsigned frame of MAVLink `version` (1 or 2) into `out`, replacing
/// its contents. In MAVLink 1 a message id over 255 leaves `out` empty, and a message whose
/// extension fields are set goes without them; either is returned for the caller to count.
pub fn encode_into(
    header: MavHeader,
    message: &MavMessage,
    version: u8,
    out: &mut Vec<u8>,
) -> Option<NeedsV2> {
    out.clear();
    if version != 1 {
        // Writing into a Vec cannot fail.
        let _ = ::mavlink::write_v2_msg(out, header, message);
        return None;
    }
    let id = message.message_id();
    if id > 255 {
        return Some(NeedsV2::MessageId(id));
    }
    let _ = ::mavlink::write_v1_msg(out, header, message);
    let mut payload = [0u8; MAX_PAYLOAD];
    // MAVLink 2 cuts trailing zeros: a payload longer than MAVLink 1's carries set extensions.
    let v2_len = message.ser(MavlinkVersion::V2, &mut payload);
    let v1_len = out.len().saturating_sub(HEADER_V1 + CRC_LEN);
    (v2_len > v1_len).then_some(NeedsV2::Extensions(id))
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
        encode_into(header(1, seq), m, 2, &mut v);
        v
    }

    fn frame_v1(m: &MavMessage, seq: u8) -> Vec<u8> {
        let mut v = Vec::new();
        assert_eq!(encode_into(header(1, seq), m, 1, &mut v), None);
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
    fn mavlink_1_and_2_frames_mixed_decode_and_are_counted_per_version() {
        let mut bytes = frame_v1(&attitude(1), 0);
        bytes.extend([0x00, 0xFE, 0x55]);
        bytes.extend(frame(&attitude(2), 1));
        bytes.extend(frame_v1(&attitude(3), 2));
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        for chunk in bytes.chunks(5) {
            d.feed(chunk, &mut out);
        }
        let got: Vec<_> = out.iter().map(|r| (r.version, r.message.clone())).collect();
        assert_eq!(
            got,
            vec![(1, attitude(1)), (2, attitude(2)), (1, attitude(3))]
        );
        assert_eq!(out[2].header.sequence, 2);
        let s = d.stats();
        assert_eq!((s.frames_v1, s.frames_v2, s.frames), (2, 1, 3));
        assert_eq!(s.garbage_bytes, 3, "{s:?}");
    }

    #[test]
    fn a_mavlink_1_frame_with_a_bad_crc_or_length_is_refused() {
        let good = frame_v1(&attitude(8), 0);
        let mut bad_crc = good.clone();
        bad_crc[8] ^= 0x01;
        // A length one short, its CRC made right: the length alone must refuse it.
        let mut short = good[..good.len() - 3].to_vec();
        short[1] -= 1;
        let crc = ::mavlink::calculate_crc(&short[1..], MavMessage::extra_crc(30));
        short.extend(crc.to_le_bytes());
        let mut bytes = bad_crc;
        bytes.extend(&short);
        bytes.extend(&good);
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&bytes, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].message, attitude(8));
        assert_eq!((d.stats().bad_crc, d.stats().bad_length), (1, 1));
    }

    #[test]
    fn a_signed_frame_is_decoded_and_flagged_untrusted() {
        let mut f = frame(&attitude(11), 0);
        f[2] = IFLAG_SIGNED;
        let body_end = f.len() - CRC_LEN;
        let crc = ::mavlink::calculate_crc(&f[1..body_end], MavMessage::extra_crc(30));
        f[body_end..].copy_from_slice(&crc.to_le_bytes());
        f.extend([0u8; SIGNATURE_LEN]);
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&f, &mut out);
        assert_eq!(out.len(), 1);
        assert!(out[0].signed);
        assert_eq!(d.stats().signed_unverified, 1);
    }

    #[test]
    fn a_stray_start_byte_of_an_unknown_id_does_not_swallow_the_next_frame() {
        // 0xFE, a length of 4, then the id byte 0xB2 (not in the common dialect).
        let mut bytes = vec![0xFE, 0x04, 0x00, 0x01, 0x01, 0xB2, 0x00];
        bytes.extend(frame(&attitude(12), 0));
        let (mut d, mut out) = (FrameDecoder::new(), Vec::new());
        d.feed(&bytes, &mut out);
        assert_eq!(out.len(), 1, "{:?}", d.stats());
        assert_eq!(d.stats().unknown_messages, 0);
    }

    #[test]
    fn in_mavlink_1_what_needs_2_is_said() {
        use ::mavlink::dialects::common::{LANDING_TARGET_DATA, ODOMETRY_DATA};
        let mut out = Vec::new();
        let big = MavMessage::ODOMETRY(ODOMETRY_DATA::default());
        assert_eq!(
            encode_into(header(1, 0), &big, 1, &mut out),
            Some(NeedsV2::MessageId(331))
        );
        assert!(out.is_empty());
        let mut lt = LANDING_TARGET_DATA {
            angle_x: 0.1,
            ..Default::default()
        };
        let m = MavMessage::LANDING_TARGET(lt.clone());
        assert_eq!(encode_into(header(1, 0), &m, 1, &mut out), None);
        assert_eq!(out[0], STX_V1);
        lt.x = 2.0;
        let m = MavMessage::LANDING_TARGET(lt);
        assert_eq!(
            encode_into(header(1, 0), &m, 1, &mut out),
            Some(NeedsV2::Extensions(149))
        );
        let (mut d, mut got) = (FrameDecoder::new(), Vec::new());
        d.feed(&out, &mut got);
        let MavMessage::LANDING_TARGET(back) = &got[0].message else {
            panic!("{got:?}");
        };
        assert_eq!((back.angle_x, back.x), (0.1, 0.0));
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
