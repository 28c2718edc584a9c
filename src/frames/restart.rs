//! Restart markers: where a frame's entropy-coded data can be entered below its top.
//!
//! Cropping a JPEG still entropy-decodes every row above the crop, since each block's DC value is
//! coded as a difference from the block before. A stream with a DRI segment resets those
//! predictions every Ri MCUs and marks the place with an RSTn marker, so decoding can begin at any
//! restart segment that starts a row of MCUs. [`RestartIndex`] finds those segments (one pass over
//! the compressed bytes, kept for as long as the same frame is decoded) and
//! [`RestartIndex::slice`] writes a smaller, valid JPEG that starts there: the header with the
//! height reduced, the entropy data from that segment on with its markers renumbered from RST0
//! (libjpeg checks their sequence), then EOI. Anything else (no DRI, progressive or multi-scan
//! frames, DNL, damaged marker sequences) is left to the ordinary decode.

/// The parts of a frame's header that restart slicing needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Layout {
    /// Offset of the first entropy-coded byte (just after the SOS segment).
    scan_start: usize,
    /// Offset of SOF's 2-byte image height, which a slice patches.
    height_at: usize,
    height: usize,
    /// Pixel rows per MCU row (8 times the largest vertical sampling factor).
    mcu_h: usize,
    mcus_per_row: usize,
    mcu_rows: usize,
    /// The restart interval Ri, in MCUs.
    interval: usize,
    /// Chroma sampled at half the luma rows: fancy upsampling blends each chroma row with the one
    /// above, so the first row of a slice (which has nothing above) differs from the whole
    /// frame's; a cut must then stay at least one output row above the first row wanted.
    vertical_chroma: bool,
}

/// SOF0/SOF1 fields: size and sampling.
struct Sof {
    width: usize,
    height: usize,
    components: usize,
    max_h: usize,
    max_v: usize,
    vertical_chroma: bool,
}

/// The restart segments of the last frame indexed, reused (and its buffers) from frame to frame.
#[derive(Debug, Default)]
pub struct RestartIndex {
    layout: Option<Layout>,
    /// The indexed frame's length and header bytes: with its markers, how a later call tells that
    /// it is handed the same frame again (a band and then its regions, from different buffers).
    len: usize,
    header: Vec<u8>,
    /// Offset of the first byte of each restart segment (segment 0 starts at `scan_start`).
    segments: Vec<usize>,
    /// Offset of the EOI marker that ends the scan.
    end: usize,
    /// How many times the entropy data was scanned (for tests: once per frame).
    scans: u64,
}

/// A big-endian 16-bit field of a segment.
fn be16(seg: &[u8], at: usize) -> Option<usize> {
    Some(u16::from_be_bytes([*seg.get(at)?, *seg.get(at + 1)?]) as usize)
}

/// Parses a SOF0/SOF1 segment body (after its length field): 8-bit, 1 to 4 components.
fn parse_sof(seg: &[u8]) -> Option<Sof> {
    let (precision, height, width) = (*seg.first()?, be16(seg, 1)?, be16(seg, 3)?);
    let components = *seg.get(5)? as usize;
    if precision != 8 || height == 0 || width == 0 || !(1..=4).contains(&components) {
        return None;
    }
    let (mut max_h, mut max_v, mut min_v) = (0, 0, usize::MAX);
    for c in 0..components {
        let hv = *seg.get(7 + 3 * c)? as usize;
        let (h, v) = (hv >> 4, hv & 15);
        if h == 0 || v == 0 {
            return None;
        }
        (max_h, max_v, min_v) = (max_h.max(h), max_v.max(v), min_v.min(v));
    }
    Some(Sof {
        width,
        height,
        components,
        max_h,
        max_v,
        vertical_chroma: min_v < max_v,
    })
}

/// Walks the header segments to SOS: the layout when the frame is a single baseline or extended
/// Huffman scan of every component with a non-zero restart interval, `None` otherwise.
fn parse_layout(data: &[u8]) -> Option<Layout> {
    let (mut i, mut sof, mut height_at, mut interval) = (2, None, 0, 0);
    loop {
        while data.get(i) == Some(&0xFF) && data.get(i + 1) == Some(&0xFF) {
            i += 1;
        }
        if *data.get(i)? != 0xFF {
            return None;
        }
        let m = *data.get(i + 1)?;
        let len = be16(data, i + 2)?;
        let seg = data.get(i + 4..(i + 2 + len).max(i + 4))?;
        match m {
            0xC0 | 0xC1 => {
                sof = Some(parse_sof(seg)?);
                height_at = i + 5;
            }
            0xDD => interval = be16(seg, 0)?,
            0xDA => {
                let sof: Sof = sof?;
                if interval == 0 || *seg.first()? as usize != sof.components {
                    return None;
                }
                return Some(layout_of(&sof, i + 2 + len, height_at, interval));
            }
            // Other frame types (progressive, lossless, arithmetic, ...), standalone markers in
            // the header, or a second image: not sliced.
            0xC2 | 0xC3 | 0xC5..=0xC7 | 0xC9..=0xCB | 0xCD..=0xCF | 0x01 | 0xD0..=0xD9 => {
                return None
            }
            _ => {}
        }
        i += 2 + len;
    }
}

/// The MCU geometry of a frame (a single-component scan codes one 8x8 block per MCU).
fn layout_of(sof: &Sof, scan_start: usize, height_at: usize, interval: usize) -> Layout {
    let (mcu_w, mcu_h) = if sof.components == 1 {
        (8, 8)
    } else {
        (8 * sof.max_h, 8 * sof.max_v)
    };
    Layout {
        scan_start,
        height_at,
        height: sof.height,
        mcu_h,
        mcus_per_row: sof.width.div_ceil(mcu_w),
        mcu_rows: sof.height.div_ceil(mcu_h),
        interval,
        vertical_chroma: sof.components > 1 && sof.vertical_chroma,
    }
}

/// Finds the restart segments of the scan from `from`: their first bytes into `segments` (cleared
/// first) and the offset of the EOI that ends the scan. `None` when a restart marker is out of
/// sequence or the scan ends in anything but EOI. One pass over the bytes, searching for 0xFF
/// with `memchr` (a word at a time).
fn scan(data: &[u8], from: usize, segments: &mut Vec<usize>) -> Option<usize> {
    segments.clear();
    segments.push(from);
    let mut i = from;
    loop {
        i += memchr::memchr(0xFF, data.get(i..)?)?;
        let mut j = i + 1;
        while data.get(j) == Some(&0xFF) {
            j += 1; // fill bytes before a marker
        }
        match *data.get(j)? {
            0x00 => {}
            m @ 0xD0..=0xD7 => {
                if (m - 0xD0) as usize != (segments.len() - 1) & 7 {
                    return None;
                }
                segments.push(j + 1);
            }
            0xD9 => return Some(j - 1),
            _ => return None,
        }
        i = j + 1;
    }
}

/// Greatest common divisor.
fn gcd(a: usize, b: usize) -> usize {
    if b == 0 {
        a
    } else {
        gcd(b, a % b)
    }
}

impl RestartIndex {
    /// How many times a frame's entropy data was scanned for its markers.
    #[cfg(test)]
    pub fn scans(&self) -> u64 {
        self.scans
    }

    /// Where its buffers are and how big (for tests: they are reused, not reallocated).
    #[cfg(test)]
    pub fn buffers(&self) -> [(*const usize, usize); 2] {
        [
            (self.segments.as_ptr(), self.segments.capacity()),
            (self.header.as_ptr().cast(), self.header.capacity()),
        ]
    }

    /// Whether the index describes `data`: the same length and header, EOI and every restart
    /// marker where they were, in sequence. That is all a slice depends on, so another frame of
    /// the same structure may use it too; a marker the index does not know of would be copied
    /// unrenumbered, which libjpeg reports as out of sequence (an error, never a wrong picture).
    fn is_for(&self, data: &[u8], layout: Layout) -> bool {
        self.layout == Some(layout)
            && self.len == data.len()
            && data.get(..layout.scan_start) == Some(&self.header[..])
            && data.get(self.end..self.end + 2) == Some(&[0xFF, 0xD9][..])
            && self.segments[1..]
                .iter()
                .enumerate()
                .all(|(n, &s)| data.get(s - 2..s) == Some(&[0xFF, 0xD0 + (n & 7) as u8][..]))
    }

    /// Indexes `data` unless the index already describes it: true when it can be sliced.
    fn refresh(&mut self, data: &[u8]) -> bool {
        let Some(layout) = parse_layout(data) else {
            return false;
        };
        if self.is_for(data, layout) {
            return true;
        }
        self.layout = None;
        self.scans += 1;
        let Some(end) = scan(data, layout.scan_start, &mut self.segments) else {
            return false;
        };
        let expected = (layout.mcus_per_row * layout.mcu_rows).div_ceil(layout.interval);
        if self.segments.len() != expected {
            return false; // damaged or cut short: the ordinary decode reports it
        }
        self.header.clear();
        self.header.extend_from_slice(&data[..layout.scan_start]);
        (self.layout, self.len, self.end) = (Some(layout), data.len(), end);
        true
    }

    /// Where to enter `data` to decode rows from `y` (full-resolution) at 1/`scale`: the restart
    /// segment and its first pixel row, the last segment that begins a row of MCUs at or above
    /// `y` (one output row above it when chroma is upsampled vertically). `None` when that is the
    /// top of the frame or the frame cannot be sliced.
    pub fn cut(&mut self, data: &[u8], y: usize, scale: usize) -> Option<(usize, usize)> {
        if y == 0 || !self.refresh(data) {
            return None;
        }
        let l = self.layout?;
        let lead = if l.vertical_chroma { scale } else { 0 };
        let last_row = y.checked_sub(lead)? / l.mcu_h;
        // A segment k starts MCU k * Ri: a row start when that is a multiple of the row's MCUs.
        let step = l.interval / gcd(l.interval, l.mcus_per_row);
        let row = last_row.min(l.mcu_rows - 1) / step * step;
        (row > 0).then(|| (row * l.mcus_per_row / l.interval, row * l.mcu_h))
    }

    /// Writes into `out` the JPEG of `data` from restart segment `k` on, whose first pixel row is
    /// `y_start` (from [`RestartIndex::cut`] on the same data), for rows up to `y_end` (one past
    /// the last wanted, full-resolution): the header up to and including SOS with the height
    /// reduced by `y_start`, the entropy data of segments `k..` with their markers renumbered from
    /// RST0, then EOI. The segments after the one holding the row of MCUs below `y_end` are left
    /// out: libjpeg reads one row of MCUs ahead (for the upsampling's context) and never further
    /// when the decode stops above the bottom, so copying them would be wasted.
    pub fn slice(&self, data: &[u8], k: usize, y_start: usize, y_end: usize, out: &mut Vec<u8>) {
        let Some(l) = self.layout else { return };
        out.clear();
        out.extend_from_slice(&data[..l.scan_start]);
        let height = (l.height - y_start) as u16;
        out[l.height_at..l.height_at + 2].copy_from_slice(&height.to_be_bytes());
        let n = self.segments.len();
        let last_row = (y_end.saturating_sub(1) / l.mcu_h + 1).min(l.mcu_rows - 1);
        let last = (((last_row + 1) * l.mcus_per_row - 1) / l.interval).min(n - 1);
        for j in k..=last {
            if j + 1 < n {
                out.extend_from_slice(&data[self.segments[j]..self.segments[j + 1] - 2]);
                if j < last {
                    out.extend_from_slice(&[0xFF, 0xD0 + ((j - k) & 7) as u8]);
                }
            } else {
                out.extend_from_slice(&data[self.segments[j]..self.end]);
            }
        }
        out.extend_from_slice(&[0xFF, 0xD9]);
    }
}
