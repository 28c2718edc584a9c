//! Recordings: camera payloads stored exactly as delivered, with an index, replayable with their
//! original timestamps.
//!
//! A recording is a directory:
//!
//! * `recording.json`: `{"version":1,"format":"yuyv"|"mjpeg","width":W,"height":H,"fps":N}`, written first.
//! * `frames.bin`: the payloads, back to back, byte-exact.
//! * `index.csv`: header `seq,t_us,offset,length`, then one line per frame, written after its payload:
//!   the driver's sequence number, the capture time in µs on the monotonic clock, and where the payload lies
//!   in `frames.bin`.
//!
//! The writer flushes and fsyncs both files at least once a second, so a crash or power loss loses at
//! most the last second. The reader accepts a recording cut at any byte: an index line that is incomplete,
//! or that points past the end of `frames.bin`, ends the replay; everything before it replays. A
//! complete line that does not parse (not a cut: the lines after it do) is one skipped frame, with
//! the reason; the frames after it replay.

use super::mjpeg::MjpegDecoder;
use super::source::{DecodeRequest, Frame, FrameError, FrameSource, SourceInfo};
use crate::vision::image::{Image, PixelFormat};
use serde::{Deserialize, Serialize};
use std::fs::File;
use std::io::{BufRead, BufReader, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// What the payloads are.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PayloadFormat {
    /// Raw 4:2:2 YUYV, `width * height * 2` bytes per frame.
    Yuyv,
    /// One JPEG per frame (possibly without Huffman tables).
    Mjpeg,
}

/// The `recording.json` header.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// Format version, 1.
    pub version: u32,
    /// Payload format.
    pub format: PayloadFormat,
    /// Frame width, px.
    pub width: usize,
    /// Frame height, px.
    pub height: usize,
    /// Nominal frame rate.
    pub fps: f64,
}

/// Errors reading or writing a recording.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// A file could not be opened, read or written.
    #[error("recording {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The OS error (ENOSPC for a full disk).
        source: std::io::Error,
    },
    /// `recording.json` is missing fields or malformed.
    #[error("recording {path}: bad header: {message}")]
    Header {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> RecordingError + '_ {
    move |source| RecordingError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// True when `dir` holds a recording.
pub fn is_recording(dir: &Path) -> bool {
    dir.join("recording.json").is_file()
}

/// Appends frames to a recording.
pub struct RecordingWriter {
    dir: PathBuf,
    frames: BufWriter<File>,
    index: BufWriter<File>,
    offset: u64,
    frames_written: u64,
    since_sync: Duration,
    sync_every: Duration,
}

impl RecordingWriter {
    /// Creates `dir` (which must not already hold a recording) and writes the header.
    ///
    /// # Errors
    /// [`RecordingError::Io`] naming the file.
    pub fn create(dir: &Path, header: &Header) -> Result<Self, RecordingError> {
        std::fs::create_dir_all(dir).map_err(io(dir))?;
        let hp = dir.join("recording.json");
        if hp.exists() {
            return Err(RecordingError::Io {
                path: hp,
                source: std::io::Error::new(
                    std::io::ErrorKind::AlreadyExists,
                    "a recording is already there",
                ),
            });
        }
        let text = serde_json::to_string(header).map_err(|e| RecordingError::Header {
            path: hp.clone(),
            message: e.to_string(),
        })?;
        std::fs::write(&hp, text + "\n").map_err(io(&hp))?;
        let fp = dir.join("frames.bin");
        let ip = dir.join("index.csv");
        let frames = BufWriter::new(File::create(&fp).map_err(io(&fp))?);
        let mut index = BufWriter::new(File::create(&ip).map_err(io(&ip))?);
        index
            .write_all(b"seq,t_us,offset,length\n")
            .map_err(io(&ip))?;
        Ok(RecordingWriter {
            dir: dir.to_path_buf(),
            frames,
            index,
            offset: 0,
            frames_written: 0,
            since_sync: Duration::ZERO,
            sync_every: Duration::from_secs(1),
        })
    }

    /// Appends one payload. `elapsed` is the time since the previous frame; once a second's worth has
    /// accumulated, both files are flushed and synced.
    ///
    /// # Errors
    /// [`RecordingError::Io`] (e.g. a full disk); what was synced before stays readable.
    pub fn append(
        &mut self,
        seq: u64,
        t_us: i64,
        payload: &[u8],
        elapsed: Duration,
    ) -> Result<(), RecordingError> {
        let fp = self.dir.join("frames.bin");
        self.frames.write_all(payload).map_err(io(&fp))?;
        let line = format!("{seq},{t_us},{},{}\n", self.offset, payload.len());
        // The payload must reach the file before its index line does.
        self.frames.flush().map_err(io(&fp))?;
        let ip = self.dir.join("index.csv");
        self.index.write_all(line.as_bytes()).map_err(io(&ip))?;
        self.offset += payload.len() as u64;
        self.frames_written += 1;
        self.since_sync += elapsed;
        if self.since_sync >= self.sync_every {
            self.sync()?;
        }
        Ok(())
    }

    /// Flushes and fsyncs both files.
    ///
    /// # Errors
    /// [`RecordingError::Io`].
    pub fn sync(&mut self) -> Result<(), RecordingError> {
        let fp = self.dir.join("frames.bin");
        let ip = self.dir.join("index.csv");
        self.frames.flush().map_err(io(&fp))?;
        self.frames.get_ref().sync_data().map_err(io(&fp))?;
        self.index.flush().map_err(io(&ip))?;
        self.index.get_ref().sync_data().map_err(io(&ip))?;
        self.since_sync = Duration::ZERO;
        Ok(())
    }

    /// Frames appended so far.
    pub fn frames_written(&self) -> u64 {
        self.frames_written
    }
}

impl Drop for RecordingWriter {
    fn drop(&mut self) {
        let _ = self.sync();
    }
}

/// One index entry.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IndexEntry {
    /// Driver sequence number.
    pub seq: u64,
    /// Capture time, µs.
    pub t_us: i64,
    /// Payload offset in `frames.bin`.
    pub offset: u64,
    /// Payload length.
    pub length: u64,
}

/// An index as read: the entries that replay, the malformed lines skipped on the way, and how many
/// lines were cut off.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Index {
    /// The entries that replay, in order.
    pub entries: Vec<IndexEntry>,
    /// Complete lines that are not `seq,t_us,offset,length`, each skipped with the frame it stood for.
    pub bad: Vec<BadLine>,
    /// Lines not replayed because the recording was cut off there.
    pub cut: usize,
}

/// A malformed index line: not a cut (complete lines follow it), so only its own frame is lost.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BadLine {
    /// How many good entries come before it.
    pub before: usize,
    /// Its line number in `index.csv` (1 is the header).
    pub line: usize,
    /// The line, shortened.
    pub text: String,
}

impl Index {
    /// Reads an index. A complete line that does not parse is skipped (and listed); the first line that
    /// is incomplete, or that points past `data_len` (the size of `frames.bin`), is where the recording
    /// was cut: it and everything after it are counted in [`Index::cut`].
    pub fn parse(text: &str, data_len: u64) -> Index {
        let complete = match text.rfind('\n') {
            Some(i) => &text[..=i],
            None => "",
        };
        let lines: Vec<&str> = complete.lines().skip(1).collect();
        let total = lines.len() + usize::from(complete.len() < text.len());
        let mut index = Index::default();
        for (n, line) in lines.iter().enumerate() {
            let Some(e) = parse_line(line) else {
                index.bad.push(BadLine {
                    before: index.entries.len(),
                    line: n + 2,
                    text: line.chars().take(60).collect(),
                });
                continue;
            };
            if e.offset
                .checked_add(e.length)
                .is_none_or(|end| end > data_len)
            {
                break;
            }
            index.entries.push(e);
        }
        index.cut = total - index.entries.len() - index.bad.len();
        index
    }
}

/// `seq,t_us,offset,length`, or `None`.
fn parse_line(line: &str) -> Option<IndexEntry> {
    let f: Vec<&str> = line.split(',').collect();
    if f.len() != 4 {
        return None;
    }
    Some(IndexEntry {
        seq: f[0].parse().ok()?,
        t_us: f[1].parse().ok()?,
        offset: f[2].parse().ok()?,
        length: f[3].parse().ok()?,
    })
}

/// [`Index::parse`] as entries and the number of lines that do not replay (skipped or cut).
pub fn parse_index(text: &str, data_len: u64) -> (Vec<IndexEntry>, usize) {
    let i = Index::parse(text, data_len);
    let lost = i.bad.len() + i.cut;
    (i.entries, lost)
}

/// Replays a recording as a [`FrameSource`], with its own timestamps.
pub struct Recording {
    header: Header,
    entries: Vec<IndexEntry>,
    dropped: usize,
    /// Malformed index lines, each replayed as a skipped frame where it stood.
    bad: Vec<BadLine>,
    /// Bad lines already replayed.
    bad_done: usize,
    /// Frames (and skipped lines) handed out.
    handed: u64,
    data: File,
    next: usize,
    decoder: MjpegDecoder,
    payload: Vec<u8>,
}

impl Recording {
    /// Opens a recording directory. JPEG payloads decode into `decode_to` (`Rgb24` or `YCbCr24`);
    /// YUYV payloads are used as they are.
    ///
    /// # Errors
    /// [`RecordingError`] for a missing or malformed header or unreadable files.
    pub fn open(dir: &Path, decode_to: PixelFormat) -> Result<Self, RecordingError> {
        let hp = dir.join("recording.json");
        let text = std::fs::read_to_string(&hp).map_err(io(&hp))?;
        let header: Header = serde_json::from_str(&text).map_err(|e| RecordingError::Header {
            path: hp.clone(),
            message: e.to_string(),
        })?;
        if header.version != 1 || header.width == 0 || header.height == 0 {
            return Err(RecordingError::Header {
                path: hp,
                message: format!("unsupported version {} or empty size", header.version),
            });
        }
        let fp = dir.join("frames.bin");
        let data = File::open(&fp).map_err(io(&fp))?;
        let data_len = data.metadata().map_err(io(&fp))?.len();
        let ip = dir.join("index.csv");
        let mut itext = String::new();
        BufReader::new(File::open(&ip).map_err(io(&ip))?)
            .read_to_string(&mut itext)
            .map_err(io(&ip))?;
        let index = Index::parse(&itext, data_len);
        Ok(Recording {
            header,
            entries: index.entries,
            dropped: index.cut,
            bad: index.bad,
            bad_done: 0,
            handed: 0,
            data,
            next: 0,
            decoder: MjpegDecoder::new(decode_to),
            payload: Vec::new(),
        })
    }

    /// The header.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// The index entries that will replay.
    pub fn entries(&self) -> &[IndexEntry] {
        &self.entries
    }

    /// Index lines dropped because the recording was cut off.
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// The raw payload of entry `i`, byte-exact.
    ///
    /// # Errors
    /// The OS error.
    pub fn payload(&mut self, i: usize) -> std::io::Result<Vec<u8>> {
        let e = self.entries[i];
        let mut buf = vec![0; e.length as usize];
        self.data.seek(SeekFrom::Start(e.offset))?;
        self.data.read_exact(&mut buf)?;
        Ok(buf)
    }
}

impl FrameSource for Recording {
    fn info(&self) -> SourceInfo {
        SourceInfo {
            decoder: match self.header.format {
                PayloadFormat::Yuyv => "none (YUYV)",
                PayloadFormat::Mjpeg => self.decoder.describe(),
            },
            cut_short: (self.dropped > 0).then_some(super::source::CutShort {
                replayed: self.entries.len(),
                indexed: self.entries.len() + self.dropped,
            }),
            frame_size: Some((self.header.width, self.header.height)),
            ..SourceInfo::of_len(Some(self.entries.len() + self.bad.len()))
        }
    }

    fn recycle(&mut self, image: Image) {
        match self.header.format {
            // A YUYV frame's buffer becomes the next payload buffer.
            PayloadFormat::Yuyv => self.payload = image.data,
            PayloadFormat::Mjpeg => self.decoder.recycle(image),
        }
    }

    fn full_res(&mut self) -> Option<&mut dyn crate::vision::detect::FullRes> {
        match self.header.format {
            PayloadFormat::Yuyv => None,
            PayloadFormat::Mjpeg => self.decoder.full_res(),
        }
    }

    fn next_frame(&mut self, req: &DecodeRequest) -> Option<Result<Frame, FrameError>> {
        self.decoder.request(req);
        let i = self.next;
        let frame = self.handed;
        if let Some(b) = self.bad.get(self.bad_done).filter(|b| b.before == i) {
            self.bad_done += 1;
            self.handed += 1;
            return Some(Err(FrameError {
                index: frame,
                source_name: format!("index.csv line {}", b.line),
                message: format!(
                    "malformed index line {:?} (not seq,t_us,offset,length): its frame is skipped, the frames after it replay",
                    b.text
                ),
            }));
        }
        let e = *self.entries.get(i)?;
        self.next += 1;
        self.handed += 1;
        let source = format!("seq{}", e.seq);
        let err = |message: String| FrameError {
            index: frame,
            source_name: source.clone(),
            message,
        };
        self.payload.resize(e.length as usize, 0);
        if let Err(x) = self
            .data
            .seek(SeekFrom::Start(e.offset))
            .and_then(|_| self.data.read_exact(&mut self.payload))
        {
            return Some(Err(err(format!("cannot read payload: {x}"))));
        }
        let (w, h) = (self.header.width, self.header.height);
        let image = match self.header.format {
            PayloadFormat::Yuyv => {
                let want = PixelFormat::Yuyv.row_bytes(w) * h;
                if self.payload.len() != want {
                    return Some(Err(err(format!(
                        "YUYV payload of {} bytes, expected {want} for {w}x{h}",
                        self.payload.len()
                    ))));
                }
                Image::from_raw(w, h, PixelFormat::Yuyv, std::mem::take(&mut self.payload))
                    .map(|i| (i, None))
                    .ok_or_else(|| "bad YUYV frame".to_string())
            }
            PayloadFormat::Mjpeg => self
                .decoder
                .decode(&self.payload)
                .map_err(|e| e.to_string()),
        };
        let scaled = self.decoder.scaled();
        Some(
            Frame::from_decoded(frame, source, e.t_us, image).map(|mut f| {
                f.scaled = scaled;
                f
            }),
        )
    }
}

/// Records from a capture session until `max_frames` frames (if given) or until `stop` is set:
/// payloads exactly as delivered, with the driver's sequence numbers and timestamps.
///
/// # Errors
/// [`RecordingError`] when writing fails (a full disk); what was synced before stays readable.
pub fn record<O: gimbal::camera::CameraOpener>(
    cap: &mut gimbal::camera::Capture<O>,
    w: &mut RecordingWriter,
    max_frames: Option<u64>,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<gimbal::camera::CaptureStats, RecordingError> {
    let mut buf = Vec::new();
    let mut last_t: Option<u64> = None;
    while !stop.load(std::sync::atomic::Ordering::Relaxed)
        && max_frames.is_none_or(|m| w.frames_written() < m)
    {
        if let gimbal::camera::CaptureEvent::Frame(meta) = cap.next(&mut buf) {
            let elapsed = last_t
                .map(|t| Duration::from_micros(meta.t_us.saturating_sub(t)))
                .unwrap_or_default();
            last_t = Some(meta.t_us);
            w.append(
                meta.sequence as u64,
                meta.t_us as i64,
                &buf[..meta.len],
                elapsed,
            )?;
        }
    }
    w.sync()?;
    Ok(cap.stats())
}

/// Reads `index.csv` line by line (for tools that only need timestamps).
///
/// # Errors
/// The OS error.
pub fn read_index(dir: &Path) -> std::io::Result<Vec<String>> {
    BufReader::new(File::open(dir.join("index.csv"))?)
        .lines()
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(format: PayloadFormat) -> Header {
        Header {
            version: 1,
            format,
            width: 4,
            height: 2,
            fps: 30.0,
        }
    }

    #[test]
    fn round_trip_is_byte_exact_with_timestamps() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("rec");
        let mut w = RecordingWriter::create(&d, &header(PayloadFormat::Yuyv)).unwrap();
        let payloads: Vec<Vec<u8>> = (0..5u8)
            .map(|i| (0..16).map(|k| k * 3 + i).collect())
            .collect();
        for (i, p) in payloads.iter().enumerate() {
            w.append(
                100 + i as u64 * 2,
                1_000_000 + i as i64 * 33_333,
                p,
                Duration::from_millis(33),
            )
            .unwrap();
        }
        drop(w);
        let mut r = Recording::open(&d, PixelFormat::Rgb24).unwrap();
        assert_eq!(r.entries().len(), 5);
        for (i, p) in payloads.iter().enumerate() {
            assert_eq!(&r.payload(i).unwrap(), p);
        }
        let f: Vec<Frame> =
            std::iter::from_fn(|| r.next_frame(&crate::frames::DecodeRequest::WHOLE))
                .map(|f| f.unwrap())
                .collect();
        assert_eq!(f.len(), 5);
        assert_eq!(f[3].t_us, 1_000_000 + 3 * 33_333);
        assert_eq!(f[3].source, "seq106");
        assert_eq!(f[3].image.data, payloads[3]);
    }

    #[test]
    fn a_recording_cut_at_any_byte_replays_up_to_the_cut() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("rec");
        let mut w = RecordingWriter::create(&d, &header(PayloadFormat::Yuyv)).unwrap();
        for i in 0..4u8 {
            w.append(i as u64, i as i64 * 10, &[i; 16], Duration::ZERO)
                .unwrap();
        }
        drop(w);
        let full_index = std::fs::read_to_string(d.join("index.csv")).unwrap();
        let full_data = std::fs::read(d.join("frames.bin")).unwrap();
        for cut in 0..full_data.len() {
            let (e, dropped) = parse_index(&full_index, cut as u64);
            assert_eq!(e.len(), cut / 16, "data cut at {cut}");
            assert_eq!(dropped, 4 - cut / 16);
        }
        for cut in 0..full_index.len() {
            let (e, _) = parse_index(&full_index[..cut], full_data.len() as u64);
            let complete_lines = full_index[..cut].matches('\n').count().saturating_sub(1);
            assert_eq!(e.len(), complete_lines, "index cut at {cut}");
        }
    }

    #[test]
    fn a_garbage_index_line_skips_its_frame_not_the_ones_after_it() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("rec");
        let mut w = RecordingWriter::create(&d, &header(PayloadFormat::Yuyv)).unwrap();
        for i in 0..4u8 {
            w.append(i as u64, i as i64 * 10, &[i; 16], Duration::ZERO)
                .unwrap();
        }
        drop(w);
        let ip = d.join("index.csv");
        let mut lines: Vec<String> = std::fs::read_to_string(&ip)
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect();
        lines.insert(2, "%%garbage%%,,".into()); // after the first frame's line
        std::fs::write(&ip, lines.join("\n") + "\n").unwrap();
        let index = Index::parse(&std::fs::read_to_string(&ip).unwrap(), 64);
        assert_eq!(index.entries.len(), 4, "{index:?}");
        assert_eq!((index.cut, index.bad.len()), (0, 1));
        assert_eq!((index.bad[0].before, index.bad[0].line), (1, 3));
        // Replayed: frame 0, the skipped line (with the reason), then frames 1..3, none cut.
        let mut r = Recording::open(&d, PixelFormat::Rgb24).unwrap();
        let info = r.info();
        assert_eq!((info.len, info.cut_short.is_none()), (Some(5), true));
        let got: Vec<Result<u64, String>> =
            std::iter::from_fn(|| r.next_frame(&DecodeRequest::WHOLE))
                .map(|f| f.map(|f| f.t_us as u64).map_err(|e| e.to_string()))
                .collect();
        assert_eq!(got.len(), 5, "{got:?}");
        assert!(
            got[1]
                .as_ref()
                .is_err_and(|e| e.contains("line 3") && e.contains("malformed")),
            "{got:?}"
        );
        let times: Vec<u64> = got
            .iter()
            .filter_map(|g| g.as_ref().ok().copied())
            .collect();
        assert_eq!(times, [0, 10, 20, 30]);
    }

    #[test]
    fn a_wrong_sized_yuyv_payload_is_a_skipped_frame() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("rec");
        let mut w = RecordingWriter::create(&d, &header(PayloadFormat::Yuyv)).unwrap();
        w.append(0, 0, &[0; 15], Duration::ZERO).unwrap();
        w.append(1, 33, &[0; 16], Duration::ZERO).unwrap();
        drop(w);
        let mut r = Recording::open(&d, PixelFormat::Rgb24).unwrap();
        assert!(r
            .next_frame(&crate::frames::DecodeRequest::WHOLE)
            .unwrap()
            .unwrap_err()
            .message
            .contains("expected 16"));
        assert!(r
            .next_frame(&crate::frames::DecodeRequest::WHOLE)
            .unwrap()
            .is_ok());
    }

    #[test]
    fn recording_from_a_capture_keeps_payloads_sequences_and_timestamps() {
        use gimbal::camera::{CameraFormat, Capture, MockOpener, MockStep, Mode};
        let payload = |n: u8| vec![n; 16];
        let steps = vec![
            MockStep::Frame {
                sequence: 5,
                t_us: 1_000_000,
                payload: payload(1),
            },
            MockStep::Timeout,
            MockStep::Frame {
                sequence: 6,
                t_us: 1_033_333,
                payload: payload(2),
            },
            MockStep::Frame {
                sequence: 9,
                t_us: 1_133_333,
                payload: payload(3),
            },
        ];
        let mode = Mode {
            format: CameraFormat::Yuyv,
            width: 4,
            height: 2,
            fps: 30.0,
        };
        let mut cap = Capture::open(
            MockOpener {
                opens: vec![Some((None, steps))].into(),
            },
            mode,
            Duration::from_millis(1),
            1,
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path().join("rec");
        let mut w = RecordingWriter::create(&d, &header(PayloadFormat::Yuyv)).unwrap();
        let stats = record(
            &mut cap,
            &mut w,
            Some(3),
            &std::sync::atomic::AtomicBool::new(false),
        )
        .unwrap();
        assert_eq!((stats.frames, stats.dropped, stats.timeouts), (3, 2, 1));
        drop(w);
        let mut r = Recording::open(&d, PixelFormat::Rgb24).unwrap();
        let f: Vec<Frame> =
            std::iter::from_fn(|| r.next_frame(&crate::frames::DecodeRequest::WHOLE))
                .map(|f| f.unwrap())
                .collect();
        assert_eq!(
            f.iter().map(|f| f.t_us).collect::<Vec<_>>(),
            vec![1_000_000, 1_033_333, 1_133_333]
        );
        assert_eq!(
            f.iter().map(|f| f.source.as_str()).collect::<Vec<_>>(),
            vec!["seq5", "seq6", "seq9"]
        );
        assert_eq!(f[2].image.data, payload(3));
    }

    #[test]
    fn bad_headers_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("recording.json"), "{\"version\":1}").unwrap();
        let e = Recording::open(dir.path(), PixelFormat::Rgb24)
            .err()
            .unwrap();
        assert!(e.to_string().contains("bad header"), "{e}");
        assert!(RecordingWriter::create(dir.path(), &header(PayloadFormat::Mjpeg)).is_err());
    }
}
