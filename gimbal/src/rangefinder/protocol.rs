//! The UNI-T UT390B serial protocol (115200 8N1), as a pure parser and command encoder.
//!
//! The device prints framed packets `*LLLLTT...CC#` (decimal digit pairs: LLLL counts the pairs after it,
//! TT is the type, CC the sum of every pair before it mod 100) mixed with free text lines that differ
//! between firmware versions. Only a framed packet whose length and checksum verify is ever reported as a
//! distance; text lines report errors (`OUT_RAN`, `... NOT MATCH`) but never distances, having no
//! checksum. Garbage is skipped and the parser resynchronises on the next `*`.

/// Commands the host sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// One measurement (`*00004#`, command 40).
    SingleShot,
    /// Rapid fire, bursts of up to 100 measurements (`*00084553#`, command 45).
    RapidStart,
    /// Stop rapid fire (`*00001#`, command 10; reported as such, unverified on every firmware).
    RapidStop,
    /// Laser pointer on (`*100515#`, command 15).
    LaserOn,
    /// Laser pointer off (`*004747#`, command 47).
    LaserOff,
}

impl Command {
    /// The bytes to send.
    pub fn bytes(self) -> &'static [u8] {
        match self {
            Command::SingleShot => b"*00004#",
            Command::RapidStart => b"*00084553#",
            Command::RapidStop => b"*00001#",
            Command::LaserOn => b"*100515#",
            Command::LaserOff => b"*004747#",
        }
    }
}

/// Builds a framed device packet of type `ty` with `payload` digit pairs, with its length and checksum
/// (for the simulator and tests).
pub fn frame(ty: u8, payload: &[u8]) -> Vec<u8> {
    let len = payload.len() + 2;
    let mut pairs = vec![(len / 100) as u8, (len % 100) as u8, ty];
    pairs.extend_from_slice(payload);
    let cc = (pairs.iter().map(|&p| p as u32).sum::<u32>() % 100) as u8;
    pairs.push(cc);
    let mut out = vec![b'*'];
    for p in pairs {
        out.extend_from_slice(format!("{p:02}").as_bytes());
    }
    out.push(b'#');
    out
}

/// A single-shot distance packet (type 40).
pub fn distance_packet(mm: u32) -> Vec<u8> {
    let d = mm.min(99_999_999);
    frame(
        40,
        &[
            (d / 1_000_000 % 100) as u8,
            (d / 10_000 % 100) as u8,
            (d / 100 % 100) as u8,
            (d % 100) as u8,
        ],
    )
}

/// A rapid-fire packet (type 45): running index, distance.
pub fn rapid_packet(index: u16, mm: u32) -> Vec<u8> {
    let d = mm.min(99_999_999);
    frame(
        45,
        &[
            (index / 100 % 100) as u8,
            (index % 100) as u8,
            (d / 1_000_000 % 100) as u8,
            (d / 10_000 % 100) as u8,
            (d / 100 % 100) as u8,
            (d % 100) as u8,
        ],
    )
}

/// What the device said.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Event {
    /// A verified distance, millimetres; `index` is the rapid-fire counter (`None` for a single shot).
    Distance {
        /// Millimetres.
        mm: u32,
        /// Rapid-fire running index.
        index: Option<u16>,
        /// Bytes of the packet, to correct the timestamp for the transmission time.
        bytes: usize,
    },
    /// The device acknowledged a command (type 60).
    Ack,
    /// The device reported a bad or unknown command (type 00).
    Rejected,
    /// Out of range (`OUT_RAN ...`, display Er154).
    OutOfRange,
    /// Could not average: weak signal or shaking (`MEDIUM.. / THICK.. NOT MATCH`, Er155/Er160).
    WeakSignal,
    /// A framed packet that failed its length or checksum check, or was cut by garbage.
    BadFrame,
    /// A verified packet of another type (3-shot summary, memory dump, confirmations).
    OtherPacket(u8),
}

const MAX_FRAME_DIGITS: usize = 64;
const MAX_LINE: usize = 256;

/// The stream parser. Feed it bytes as they arrive; it never panics and never allocates per byte.
#[derive(Debug, Default, Clone)]
pub struct Parser {
    in_frame: bool,
    digits: Vec<u8>,
    line: Vec<u8>,
}

impl Parser {
    /// A parser waiting for the first packet.
    pub fn new() -> Self {
        Parser::default()
    }

    /// Consumes bytes, pushing what they complete onto `out`.
    pub fn feed(&mut self, bytes: &[u8], out: &mut Vec<Event>) {
        for &b in bytes {
            self.byte(b, out);
        }
    }

    fn byte(&mut self, b: u8, out: &mut Vec<Event>) {
        if self.in_frame {
            match b {
                b'0'..=b'9' if self.digits.len() < MAX_FRAME_DIGITS => self.digits.push(b - b'0'),
                b'#' => {
                    self.in_frame = false;
                    out.push(self.finish_frame());
                }
                b'*' => {
                    // A new frame starts inside this one: the first was cut.
                    out.push(Event::BadFrame);
                    self.digits.clear();
                }
                _ => {
                    out.push(Event::BadFrame);
                    self.in_frame = false;
                    self.digits.clear();
                    self.text(b, out);
                }
            }
            return;
        }
        if b == b'*' {
            self.in_frame = true;
            self.digits.clear();
            return;
        }
        self.text(b, out);
    }

    fn text(&mut self, b: u8, out: &mut Vec<Event>) {
        match b {
            b'\n' => {
                if let Some(e) = classify_line(&self.line) {
                    out.push(e);
                }
                self.line.clear();
            }
            b'\r' => {}
            _ if self.line.len() < MAX_LINE => self.line.push(b),
            _ => {}
        }
    }

    fn finish_frame(&mut self) -> Event {
        let d = std::mem::take(&mut self.digits);
        if d.len() < 8 || !d.len().is_multiple_of(2) {
            return Event::BadFrame;
        }
        let pairs: Vec<u32> = d
            .chunks_exact(2)
            .map(|p| (p[0] * 10 + p[1]) as u32)
            .collect();
        let len = (pairs[0] * 100 + pairs[1]) as usize;
        if len != pairs.len() - 2 {
            return Event::BadFrame;
        }
        let (body, cc) = pairs.split_at(pairs.len() - 1);
        if body.iter().sum::<u32>() % 100 != cc[0] {
            return Event::BadFrame;
        }
        let ty = pairs[2] as u8;
        let payload = &pairs[3..pairs.len() - 1];
        let bytes = d.len() + 2;
        let mm = |p: &[u32]| p.iter().fold(0u32, |a, &v| a * 100 + v);
        match (ty, payload.len()) {
            (40, 4) => Event::Distance {
                mm: mm(payload),
                index: None,
                bytes,
            },
            (45, 6) => Event::Distance {
                mm: mm(&payload[2..]),
                index: Some((payload[0] * 100 + payload[1]) as u16),
                bytes,
            },
            (60, 0) => Event::Ack,
            (0, 0) => Event::Rejected,
            (40, _) | (45, _) => Event::BadFrame,
            (t, _) => Event::OtherPacket(t),
        }
    }
}

fn classify_line(line: &[u8]) -> Option<Event> {
    let s = String::from_utf8_lossy(line);
    let s = s.trim();
    if s.starts_with("OUT_RAN") {
        Some(Event::OutOfRange)
    } else if s.contains("NOT MATCH") || s.starts_with("BIASVolate") {
        Some(Event::WeakSignal)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn parse(bytes: &[u8]) -> Vec<Event> {
        let mut p = Parser::new();
        let mut out = Vec::new();
        p.feed(bytes, &mut out);
        out
    }

    #[test]
    fn the_published_frames_decode() {
        assert_eq!(
            parse(b"*0006400000112784#"),
            vec![Event::Distance {
                mm: 1127,
                index: None,
                bytes: 18
            }]
        );
        assert_eq!(
            parse(b"*0006400000319269#"),
            vec![Event::Distance {
                mm: 3192,
                index: None,
                bytes: 18
            }]
        );
        assert_eq!(
            parse(b"*00084500750000060539#"),
            vec![Event::Distance {
                mm: 605,
                index: Some(75),
                bytes: 22
            }]
        );
        assert_eq!(parse(b"*00026062#"), vec![Event::Ack]);
        assert_eq!(parse(b"*00020002#"), vec![Event::Rejected]);
        assert_eq!(parse(b"*000720150000000042#"), vec![Event::OtherPacket(20)]);
        assert_eq!(distance_packet(1127), b"*0006400000112784#".to_vec());
        assert_eq!(rapid_packet(75, 605), b"*00084500750000060539#".to_vec());
    }

    #[test]
    fn text_and_glued_packets_as_the_firmware_prints_them() {
        let s = b"Dist: 1127,curtemp =22\r\nV2.0\r\n\r\nnDist: 1127,tempDv=0 \r\n*0006400000112784#*00026062#pInitDataWrite TRUE\r\nOUT_RAN dist = 30\r\nMEDIUM2 AND THIN NOT MATCH\r\n";
        let e = parse(s);
        assert_eq!(
            e,
            vec![
                Event::Distance {
                    mm: 1127,
                    index: None,
                    bytes: 18
                },
                Event::Ack,
                Event::OutOfRange,
                Event::WeakSignal
            ]
        );
    }

    #[test]
    fn a_bad_checksum_or_length_is_rejected_and_the_next_packet_still_found() {
        assert_eq!(parse(b"*0006400000112785#"), vec![Event::BadFrame]);
        assert_eq!(parse(b"*000640000011278#"), vec![Event::BadFrame]);
        assert_eq!(parse(b"*0007400000112784#"), vec![Event::BadFrame]);
        assert_eq!(
            parse(b"*00064000x0112784#*0006400000112784#"),
            vec![
                Event::BadFrame,
                Event::Distance {
                    mm: 1127,
                    index: None,
                    bytes: 18
                }
            ]
        );
        assert_eq!(
            parse(b"*000640*0006400000112784#"),
            vec![
                Event::BadFrame,
                Event::Distance {
                    mm: 1127,
                    index: None,
                    bytes: 18
                }
            ]
        );
    }

    /// The packet the device sends for a distance (rapid fire when indexed).
    fn packet(mm: u32, index: Option<u16>) -> Vec<u8> {
        match index {
            Some(i) => rapid_packet(i, mm),
            None => distance_packet(mm),
        }
    }

    fn garbage() -> impl Strategy<Value = Vec<u8>> {
        proptest::collection::vec(
            prop_oneof![any::<u8>(), Just(b'*'), Just(b'#'), Just(b'0'), Just(b'\n')],
            0..40,
        )
    }

    /// 2000 cases in the normal suite; `BT_FUZZ_CASES=N` for a long fuzzing run.
    fn cases() -> u32 {
        std::env::var("BT_FUZZ_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(2000)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(cases()))]
        /// Valid packets embedded in random bytes: every one is found (unless garbage ran into it),
        /// nothing is invented, nothing panics.
        #[test]
        fn fuzz_valid_packets_in_garbage(items in proptest::collection::vec((garbage(), 0u32..40_000_000, proptest::option::of(0u16..100)), 0..12)) {
            let mut stream = Vec::new();
            let mut sent = Vec::new();
            for (g, mm, idx) in &items {
                // Garbage that ends inside an unterminated frame eats the next packet's start: close it
                // with a newline first, as a line of text would.
                stream.extend_from_slice(g);
                stream.push(b'\n');
                let pk = packet(*mm, *idx);
                stream.extend_from_slice(&pk);
                sent.push((*mm, *idx));
            }
            let got: Vec<(u32, Option<u16>)> = parse(&stream).into_iter().filter_map(|e| match e {
                Event::Distance { mm, index, .. } => Some((mm, index)),
                _ => None,
            }).collect();
            // Every valid packet is found, in order; a random frame that happens to verify may add one
            // between them, but only if the garbage itself spelled out a valid packet.
            let mut it = got.iter();
            for s in &sent {
                prop_assert!(it.any(|g| g == s), "lost {:?}; got {:?}", s, got);
            }
        }

        #[test]
        fn fuzz_random_bytes_never_yield_an_unverified_distance(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
            for e in parse(&bytes) {
                if let Event::Distance { mm, index, .. } = e {
                    // It verified: re-encoding it must give a substring of the input.
                    let pk = packet(mm, index);
                    prop_assert!(bytes.windows(pk.len()).any(|w| w == &pk[..]));
                }
            }
        }
    }
}
