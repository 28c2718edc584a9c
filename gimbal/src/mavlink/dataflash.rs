//! An ArduPilot dataflash log (`.BIN`, written on the autopilot's SD card): records that each start
//! with 0xA3 0x95 and a type byte, their layout given by the log itself in FMT records (type 128:
//! the type, its length, a 4-letter name, up to 16 format characters and up to 64 bytes of
//! comma-separated labels). Every ArduPilot version logs its own layouts, so nothing here knows ATT
//! or GPS: they are looked up by name and label.
//!
//! A record of a type no FMT has described has no known length: bytes are skipped up to the next
//! header, and counted. The last record, when the log was cut inside it (power pulled mid-write),
//! is dropped and said so.

use std::collections::HashMap;

/// Every record starts with these.
const HEAD: [u8; 2] = [0xA3, 0x95];
/// The type of the records that describe the others.
const FMT_TYPE: u8 = 128;
/// An FMT record's length, header included: type, length, name[4], format[16], labels[64].
const FMT_LEN: usize = 89;

/// A field as the log holds it.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// An integer field, as stored (a centi-scaled `c`/`e` one still × 100, `L` in degrees × 10⁷).
    Int(i64),
    /// A float field.
    Real(f64),
    /// A text field (`n`, `N`, `Z`), up to its first NUL.
    Text(String),
    /// An `a` field: 32 int16.
    Array(Vec<i16>),
}

/// The layout of one record type, from its FMT.
#[derive(Debug, Clone, PartialEq)]
pub struct Format {
    /// The record type.
    pub kind: u8,
    /// The record's length, header included.
    pub len: usize,
    /// Its name (ATT, GPS...).
    pub name: String,
    /// One character a field.
    pub chars: Vec<u8>,
    /// One label a field.
    pub labels: Vec<String>,
}

/// One record, decoded.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Its type.
    pub kind: u8,
    /// Its fields, in the FMT's order.
    pub values: Vec<Value>,
}

/// What a log held.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Dataflash {
    /// The layouts, by type.
    pub formats: HashMap<u8, Format>,
    /// Its records other than FMT, in the order written.
    pub records: Vec<Record>,
    /// Headers of a type no FMT described (their bytes are among the skipped ones).
    pub unknown_records: u64,
    /// Bytes skipped to find the next header.
    pub skipped_bytes: u64,
    /// The log ended inside a record, which was dropped.
    pub cut_final_record: bool,
}

/// Why bytes are not a dataflash log.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("not an ArduPilot dataflash log: it does not start with an FMT record (0xA3 0x95 0x80)")]
pub struct NotDataflash;

/// Bytes a field of this format character takes, or None for a character no ArduPilot writes.
fn field_size(c: u8) -> Option<usize> {
    Some(match c {
        b'b' | b'B' | b'M' => 1,
        b'h' | b'H' | b'c' | b'C' | b'g' => 2,
        b'i' | b'I' | b'f' | b'n' | b'e' | b'E' | b'L' => 4,
        b'd' | b'q' | b'Q' => 8,
        b'N' => 16,
        b'Z' | b'a' => 64,
        _ => return None,
    })
}

/// Text up to its first NUL (fields are NUL-padded, not always NUL-terminated).
fn text(b: &[u8]) -> String {
    let end = b.iter().position(|&c| c == 0).unwrap_or(b.len());
    String::from_utf8_lossy(&b[..end]).into_owned()
}

/// An IEEE half-precision float (format `g`), widened.
fn half(h: u16) -> f64 {
    let sign = if h & 0x8000 != 0 { -1.0 } else { 1.0 };
    let (exp, frac) = (i32::from((h >> 10) & 0x1f), f64::from(h & 0x3ff));
    sign * match exp {
        0 => frac * 2f64.powi(-24),
        31 if frac == 0.0 => f64::INFINITY,
        31 => f64::NAN,
        _ => (1.0 + frac / 1024.0) * 2f64.powi(exp - 15),
    }
}

/// One field of character `c` from `b` (exactly its size), little-endian as the autopilot wrote it.
fn field(c: u8, b: &[u8]) -> Value {
    let n = |k: usize| -> [u8; 8] {
        let mut a = [0; 8];
        a[..k].copy_from_slice(&b[..k]);
        a
    };
    match c {
        b'b' => Value::Int(i64::from(b[0] as i8)),
        b'B' | b'M' => Value::Int(i64::from(b[0])),
        b'h' | b'c' => Value::Int(i64::from(i16::from_le_bytes([b[0], b[1]]))),
        b'H' | b'C' => Value::Int(i64::from(u16::from_le_bytes([b[0], b[1]]))),
        b'i' | b'e' | b'L' => Value::Int(i64::from(i32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
        b'I' | b'E' => Value::Int(i64::from(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
        b'f' => Value::Real(f64::from(f32::from_le_bytes([b[0], b[1], b[2], b[3]]))),
        b'g' => Value::Real(half(u16::from_le_bytes([b[0], b[1]]))),
        b'd' => Value::Real(f64::from_le_bytes(n(8))),
        b'q' => Value::Int(i64::from_le_bytes(n(8))),
        // A u64 beyond i64 is no time or count a log reaches; it wraps rather than fails.
        b'Q' => Value::Int(u64::from_le_bytes(n(8)) as i64),
        b'a' => Value::Array(
            b.chunks(2)
                .map(|p| i16::from_le_bytes([p[0], p[1]]))
                .collect(),
        ),
        _ => Value::Text(text(b)),
    }
}

impl Format {
    /// The layout an FMT record's payload gives, or None when its characters are unknown or do not
    /// add up to its length (a damaged FMT: its records are then skipped as unknown).
    fn from_fmt(p: &[u8]) -> Option<Format> {
        let chars: Vec<u8> = text(&p[6..22]).into_bytes();
        let size: Option<usize> = chars.iter().map(|&c| field_size(c)).sum();
        let len = usize::from(p[1]);
        if size? + 3 != len {
            return None;
        }
        let labels = text(&p[22..86]);
        Some(Format {
            kind: p[0],
            len,
            name: text(&p[2..6]),
            chars,
            labels: labels.split(',').map(str::to_string).collect(),
        })
    }

    /// A record's fields from its payload (the record less its header).
    fn decode(&self, mut p: &[u8]) -> Vec<Value> {
        let each = self.chars.iter().map(|&c| {
            let (b, rest) = p.split_at(field_size(c).unwrap_or(0));
            p = rest;
            field(c, b)
        });
        each.collect()
    }

    /// Where the field `label` is, and its format character.
    pub fn field(&self, label: &str) -> Option<(usize, u8)> {
        let i = self.labels.iter().position(|l| l == label)?;
        self.chars.get(i).map(|&c| (i, c))
    }
}

/// Reads a `.BIN`'s bytes.
///
/// # Errors
/// The bytes do not start with an FMT record: not a dataflash log.
pub fn dataflash_from_bytes(bytes: &[u8]) -> Result<Dataflash, NotDataflash> {
    if !bytes.starts_with(&[HEAD[0], HEAD[1], FMT_TYPE]) {
        return Err(NotDataflash);
    }
    let mut log = Dataflash::default();
    let mut at = 0;
    while at + HEAD.len() < bytes.len() {
        if bytes[at..at + 2] != HEAD {
            (at, log.skipped_bytes) = (at + 1, log.skipped_bytes + 1);
            continue;
        }
        let kind = bytes[at + 2];
        let len = match log.formats.get(&kind) {
            _ if kind == FMT_TYPE => FMT_LEN,
            Some(f) => f.len,
            None => {
                log.unknown_records += 1;
                (at, log.skipped_bytes) = (at + 1, log.skipped_bytes + 1);
                continue;
            }
        };
        let Some(record) = bytes.get(at..at + len) else {
            log.cut_final_record = true;
            break;
        };
        log.take(kind, &record[3..]);
        at += len;
    }
    Ok(log)
}

impl Dataflash {
    fn take(&mut self, kind: u8, payload: &[u8]) {
        if kind == FMT_TYPE {
            if let Some(f) = Format::from_fmt(payload) {
                self.formats.insert(f.kind, f);
            }
            return;
        }
        let values = self.formats[&kind].decode(payload);
        self.records.push(Record { kind, values });
    }

    /// The layout of the records named `name`, when the log describes them.
    pub fn format_named(&self, name: &str) -> Option<&Format> {
        self.formats.values().find(|f| f.name == name)
    }

    /// The records named `name`, in the order written.
    pub fn named<'a>(&'a self, name: &str) -> impl Iterator<Item = &'a Record> + 'a {
        let kind = self.format_named(name).map(|f| f.kind);
        self.records.iter().filter(move |r| Some(r.kind) == kind)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fmt(kind: u8, len: u8, name: &str, chars: &str, labels: &str) -> Vec<u8> {
        let mut r = vec![HEAD[0], HEAD[1], FMT_TYPE, kind, len];
        let pad = |s: &str, n: usize| {
            let mut b = s.as_bytes().to_vec();
            b.resize(n, 0);
            b
        };
        r.extend(pad(name, 4));
        r.extend(pad(chars, 16));
        r.extend(pad(labels, 64));
        r
    }

    /// The FMT record that describes FMT records themselves, as a log starts.
    fn fmt_of_fmt() -> Vec<u8> {
        fmt(
            FMT_TYPE,
            89,
            "FMT",
            "BBnNZ",
            "Type,Length,Name,Format,Labels",
        )
    }

    /// A log describing FMT and a TST record (TimeUS, a centi-degree and a float), with `n` of them.
    fn log(n: u64) -> Vec<u8> {
        let mut b = fmt_of_fmt();
        b.extend(fmt(200, 17, "TST", "Qcf", "TimeUS,Roll,Alt"));
        for k in 0..n {
            b.extend([HEAD[0], HEAD[1], 200]);
            b.extend((1000 * k).to_le_bytes());
            b.extend((-4500i16).to_le_bytes());
            b.extend(2.5f32.to_le_bytes());
        }
        b
    }

    #[test]
    fn records_come_back_by_name_and_label_as_written() {
        let d = dataflash_from_bytes(&log(3)).unwrap();
        let f = d.format_named("TST").unwrap();
        assert_eq!(f.field("Roll"), Some((1, b'c')));
        let times: Vec<_> = d.named("TST").map(|r| r.values[0].clone()).collect();
        assert_eq!(times, [0, 1000, 2000].map(Value::Int));
        let r = d.named("TST").next().unwrap();
        assert_eq!(r.values[1..], [Value::Int(-4500), Value::Real(2.5)]);
        assert_eq!((d.unknown_records, d.skipped_bytes), (0, 0));
        assert!(!d.cut_final_record);
    }

    #[test]
    fn a_half_float_widens_exactly() {
        assert_eq!(half(0x3c00), 1.0);
        assert_eq!(half(0xc100), -2.5);
        assert_eq!(half(0x0001), 2f64.powi(-24));
    }

    #[test]
    fn a_cut_final_record_is_dropped_and_said() {
        let mut b = log(3);
        b.truncate(b.len() - 5);
        let d = dataflash_from_bytes(&b).unwrap();
        assert_eq!(d.named("TST").count(), 2);
        assert!(d.cut_final_record);
    }

    #[test]
    fn a_record_of_an_unknown_type_is_skipped_to_the_next_header_and_counted() {
        let mut b = log(1);
        b.extend([HEAD[0], HEAD[1], 77, 1, 2, 3, 4]);
        b.extend(log(2).split_off(log(0).len()));
        let d = dataflash_from_bytes(&b).unwrap();
        assert_eq!(d.named("TST").count(), 3);
        assert_eq!((d.unknown_records, d.skipped_bytes), (1, 7));
    }

    #[test]
    fn bytes_that_do_not_start_with_an_fmt_are_not_a_log() {
        assert_eq!(dataflash_from_bytes(b"\xfe\x1c\x00\x01"), Err(NotDataflash));
        assert_eq!(dataflash_from_bytes(&[]), Err(NotDataflash));
        let mut b = log(1);
        b[2] = 200;
        assert_eq!(dataflash_from_bytes(&b), Err(NotDataflash));
    }

    #[test]
    fn an_fmt_whose_characters_do_not_add_up_to_its_length_describes_nothing() {
        let mut b = fmt_of_fmt();
        b.extend(fmt(201, 12, "BAD", "Qcf", "TimeUS,Roll,Alt"));
        b.extend([HEAD[0], HEAD[1], 201, 0, 0, 0, 0, 0, 0, 0, 0, 0]);
        let d = dataflash_from_bytes(&b).unwrap();
        assert!(d.format_named("BAD").is_none());
        assert_eq!(d.unknown_records, 1);
    }
}
