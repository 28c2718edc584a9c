//! Reading logs back after a crash: a CSV log cut at any byte (power loss, SIGKILL mid-write) reads up
//! to its last complete record; the partial one is dropped and reported.

use std::path::{Path, PathBuf};

pub mod restamp;

/// An error of the log files (writing them, or reading one back). Each names the file; the cause
/// is kept as the error's source.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The file could not be created, opened, written, synced or renamed.
    #[error("cannot {op} log {path}")]
    Io {
        /// What was being done (`create`, `write`, `read`).
        op: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error (ENOSPC for a full disk).
        source: std::io::Error,
    },
    /// A record could not be written as CSV or read back as CSV.
    #[error("log {path}: bad CSV record")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The CSV error (with its position when reading).
        source: csv::Error,
    },
    /// A record could not be written or read as JSON.
    #[error("log {path}: bad JSON record")]
    Json {
        /// The file.
        path: PathBuf,
        /// The JSON error.
        source: serde_json::Error,
    },
    /// After a write error (a full disk) records are refused until a new file can be started.
    #[error("log {path}: the disk was full; record not written")]
    Refused {
        /// The file that failed.
        path: PathBuf,
    },
    /// Re-stamping the current file failed (the original file is then untouched).
    #[error("log {path}: cannot restamp it")]
    Restamp {
        /// The file.
        path: PathBuf,
        /// The I/O, CSV or JSON error, or the missing column.
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// A column the reader needs is not in the file.
    #[error("log {path}: no column {column}")]
    NoColumn {
        /// The file.
        path: PathBuf,
        /// The column.
        column: String,
    },
}

fn io_error<'a>(op: &'static str, path: &'a Path) -> impl FnOnce(std::io::Error) -> LogError + 'a {
    move |source| LogError::Io {
        op,
        path: path.into(),
        source,
    }
}

fn csv_error(path: &Path) -> impl FnOnce(csv::Error) -> LogError + '_ {
    move |source| LogError::Csv {
        path: path.into(),
        source,
    }
}

/// The records of a CSV log and whether a partial last record was dropped.
///
/// # Errors
/// [`LogError`] when the file cannot be read or a complete record does not parse.
pub fn read_csv_log(path: &Path) -> Result<(Vec<csv::StringRecord>, bool), LogError> {
    read_csv_log_with_headers(path).map(|(_, rows, partial)| (rows, partial))
}

/// Rows of numbers, one `Option` per requested column.
pub type NumericRows = Vec<Vec<Option<f64>>>;

/// The named columns of a CSV log, as numbers (`None` where a field is empty or not a finite
/// number), one row per complete record, and whether a partial last record was dropped.
///
/// # Errors
/// [`LogError`] when the file cannot be read, a record does not parse, or a column is missing.
pub fn read_csv_columns(path: &Path, names: &[&str]) -> Result<(NumericRows, bool), LogError> {
    let (headers, rows, partial) = read_csv_log_with_headers(path)?;
    if headers.is_empty() && rows.is_empty() {
        // A log that never got a record (a run whose laser never fired) has no header either.
        return Ok((Vec::new(), partial));
    }
    let idx: Vec<usize> = names
        .iter()
        .map(|n| {
            headers
                .iter()
                .position(|c| c == *n)
                .ok_or_else(|| LogError::NoColumn {
                    path: path.into(),
                    column: n.to_string(),
                })
        })
        .collect::<Result<_, _>>()?;
    let values = rows
        .iter()
        .map(|r| {
            idx.iter()
                .map(|&i| {
                    r.get(i)
                        .and_then(|v| v.parse::<f64>().ok())
                        .filter(|v| v.is_finite())
                })
                .collect()
        })
        .collect();
    Ok((values, partial))
}

/// [`read_csv_log`] with the log's header, so a reader can find its columns by name.
///
/// # Errors
/// As [`read_csv_log`].
pub fn read_csv_log_with_headers(
    path: &Path,
) -> Result<(csv::StringRecord, Vec<csv::StringRecord>, bool), LogError> {
    let bytes = std::fs::read(path).map_err(io_error("read", path))?;
    let complete = bytes
        .iter()
        .rposition(|&b| b == b'\n')
        .map(|i| i + 1)
        .unwrap_or(0);
    let partial = complete < bytes.len();
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(&bytes[..complete]);
    let headers = r.headers().map_err(csv_error(path))?.clone();
    let rows: Result<Vec<_>, _> = r.records().collect();
    rows.map(|v| (headers, v, partial)).map_err(csv_error(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_cut_at_any_byte_reads_up_to_its_last_complete_record() {
        let dir = tempfile::tempdir().unwrap();
        let full = "frame,t_us,x\n0,0,1.5\n1,33333,2.5\n2,66666,\n3,99999,4.25\n";
        let p = dir.path().join("frames.csv");
        for cut in 0..=full.len() {
            std::fs::write(&p, &full[..cut]).unwrap();
            let (rows, partial) = read_csv_log(&p).unwrap();
            let complete_lines = full[..cut].matches('\n').count();
            assert_eq!(rows.len(), complete_lines.saturating_sub(1), "cut {cut}");
            assert_eq!(
                partial,
                !full[..cut].is_empty() && !full[..cut].ends_with('\n'),
                "cut {cut}"
            );
            for (i, r) in rows.iter().enumerate() {
                assert_eq!(&r[0], i.to_string().as_str());
            }
        }
    }

    #[test]
    fn a_log_that_never_got_a_record_has_no_rows_rather_than_no_columns() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("laser.csv");
        std::fs::write(&p, "").unwrap();
        let (rows, partial) = read_csv_columns(&p, &["t_us", "distance_mm"]).unwrap();
        assert!(rows.is_empty() && !partial);
        std::fs::write(&p, "t_us,kind\n").unwrap();
        assert!(read_csv_columns(&p, &["t_us", "distance_mm"]).is_err());
    }
}

/// A byte-counting writer.
struct Counting<W: std::io::Write> {
    inner: W,
    bytes: u64,
}

impl<W: std::io::Write> std::io::Write for Counting<W> {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(b)?;
        self.bytes += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// The format of a log file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LogFormat {
    /// CSV with a header line.
    Csv,
    /// One JSON object per line.
    JsonLines,
}

impl LogFormat {
    fn ext(self) -> &'static str {
        match self {
            LogFormat::Csv => "csv",
            LogFormat::JsonLines => "jsonl",
        }
    }
}

type FileSink = Counting<std::io::BufWriter<std::fs::File>>;

/// Where records go: a CSV writer (which owns the header) or plain lines.
enum Sink {
    Csv(Box<csv::Writer<FileSink>>),
    Lines(FileSink),
}

impl Sink {
    fn bytes(&self) -> u64 {
        match self {
            Sink::Csv(w) => w.get_ref().bytes,
            Sink::Lines(w) => w.bytes,
        }
    }

    fn flush(&mut self) -> std::io::Result<()> {
        use std::io::Write;
        match self {
            Sink::Csv(w) => w.flush(),
            Sink::Lines(w) => w.flush(),
        }
    }

    fn file(&self) -> &std::fs::File {
        match self {
            Sink::Csv(w) => w.get_ref().inner.get_ref(),
            Sink::Lines(w) => w.inner.get_ref(),
        }
    }
}

/// A log (CSV, or JSON lines) that starts a new file (a CSV with its own header) when the current one
/// passes `max_bytes`, and deletes the oldest files beyond `max_files`, so a long day of flights cannot
/// fill the card. Files are `STEM.csv`, then `STEM.1.csv`, `STEM.2.csv`, ... (`.jsonl` likewise).
/// Every record reaches the kernel whole when written (a killed process loses none); [`sync`]
/// (Self::sync) makes them durable.
pub struct RotatingLog {
    dir: std::path::PathBuf,
    stem: String,
    format: LogFormat,
    max_bytes: u64,
    max_files: usize,
    index: usize,
    sink: Sink,
    /// Set when a write failed (disk full): records are refused, and a new file is tried every
    /// [`RETRY_EVERY`] records, so logging resumes by itself once there is room again.
    failed: bool,
    refused: u64,
}

/// Records refused between attempts to start a new file after a write error (about a second of frames).
pub const RETRY_EVERY: u64 = 30;

fn file_name(stem: &str, i: usize, format: LogFormat) -> String {
    let ext = format.ext();
    if i == 0 {
        format!("{stem}.{ext}")
    } else {
        format!("{stem}.{i}.{ext}")
    }
}

impl RotatingLog {
    /// Creates `dir/STEM.csv`.
    ///
    /// # Errors
    /// The OS error, naming the file.
    pub fn create(
        dir: &Path,
        stem: &str,
        max_bytes: u64,
        max_files: usize,
    ) -> Result<Self, LogError> {
        Self::create_as(LogFormat::Csv, dir, stem, max_bytes, max_files)
    }

    /// Creates `dir/STEM.csv` or `dir/STEM.jsonl`.
    ///
    /// # Errors
    /// The OS error, naming the file.
    pub fn create_as(
        format: LogFormat,
        dir: &Path,
        stem: &str,
        max_bytes: u64,
        max_files: usize,
    ) -> Result<Self, LogError> {
        let sink = Self::open(dir, stem, 0, format)?;
        Ok(RotatingLog {
            dir: dir.to_path_buf(),
            stem: stem.into(),
            format,
            max_bytes: max_bytes.max(1024),
            max_files: max_files.max(1),
            index: 0,
            sink,
            failed: false,
            refused: 0,
        })
    }

    fn sink_for(format: LogFormat, f: std::fs::File, bytes: u64, header: bool) -> Sink {
        let inner = Counting {
            inner: std::io::BufWriter::new(f),
            bytes,
        };
        match format {
            // A small csv buffer, so the byte count (taken below it) stays close to the file's.
            LogFormat::Csv => Sink::Csv(Box::new(
                csv::WriterBuilder::new()
                    .buffer_capacity(256)
                    .has_headers(header)
                    .from_writer(inner),
            )),
            LogFormat::JsonLines => Sink::Lines(inner),
        }
    }

    fn open(dir: &Path, stem: &str, i: usize, format: LogFormat) -> Result<Sink, LogError> {
        let p = dir.join(file_name(stem, i, format));
        let f = std::fs::File::create(&p).map_err(io_error("create", &p))?;
        Ok(Self::sink_for(format, f, 0, true))
    }

    fn path(&self) -> std::path::PathBuf {
        self.dir
            .join(file_name(&self.stem, self.index, self.format))
    }

    /// Appends a record (rotating first when the file is full).
    ///
    /// After a write error (a full disk) the file is left as it is: everything synced before stays
    /// readable, and a record cut by the error is its last line, which [`read_csv_log`] drops. Records
    /// are then refused (an error each, for the caller to count) and a new file (a CSV with its own
    /// header) is tried every [`RETRY_EVERY`] records, so logging resumes once there is room again.
    ///
    /// # Errors
    /// The write error, or that the record was refused while the disk is full.
    pub fn write<T: serde::Serialize>(&mut self, rec: &T) -> Result<(), LogError> {
        let path = self.path();
        if self.failed {
            self.refused += 1;
            if !self.refused.is_multiple_of(RETRY_EVERY) {
                return Err(LogError::Refused { path });
            }
            self.rotate()?;
            self.failed = false;
        } else if self.sink.bytes() >= self.max_bytes {
            if let Err(e) = self.sync() {
                self.failed = true;
                return Err(io_error("sync", &path)(e));
            }
            self.rotate()?;
        }
        let path = self.path();
        // Serialise, then make sure the whole record reached the file: a record is either written
        // whole or marks the file as failed.
        let r: Result<(), LogError> = match &mut self.sink {
            Sink::Csv(w) => w
                .serialize(rec)
                .and_then(|_| Ok(w.flush()?))
                .map_err(csv_error(&path)),
            Sink::Lines(w) => {
                use std::io::Write;
                serde_json::to_vec(rec)
                    .map_err(|source| LogError::Json {
                        path: path.clone(),
                        source,
                    })
                    .and_then(|mut line| {
                        line.push(b'\n');
                        w.write_all(&line)
                            .and_then(|_| w.flush())
                            .map_err(io_error("write", &path))
                    })
            }
        };
        if let Err(e) = r {
            self.failed = true;
            return Err(e);
        }
        Ok(())
    }

    /// Starts the next file (deleting the oldest beyond the limit).
    fn rotate(&mut self) -> Result<(), LogError> {
        let next = Self::open(&self.dir, &self.stem, self.index + 1, self.format)?;
        self.index += 1;
        // Dropping the old writer flushes what it still holds (a record cut by a full disk is then
        // completed if there is room again, or stays the file's cut last line).
        drop(std::mem::replace(&mut self.sink, next));
        if self.index >= self.max_files {
            let _ = std::fs::remove_file(self.dir.join(file_name(
                &self.stem,
                self.index - self.max_files,
                self.format,
            )));
        }
        Ok(())
    }

    /// Fills field `dst` of every record of the current file that has it empty (CSV) or null/absent
    /// (JSON lines) with `src - zero` (integer µs): the records written before the Pixhawk time was
    /// known, stamped once it is. The file is rewritten beside itself, fsynced and renamed over the
    /// original, so a crash leaves either the old or the new file, whole. Returns the records stamped.
    ///
    /// # Errors
    /// A missing column, or the I/O error (the original file is then untouched).
    pub fn restamp(&mut self, src: &str, dst: &str, zero: f64) -> Result<usize, LogError> {
        let mark = None;
        self.restamp_with(&restamp::Stamp {
            src,
            dst,
            zero,
            mark,
        })
    }

    /// As [`RotatingLog::restamp`], with the stamp's mark set on the records it stamps.
    ///
    /// # Errors
    /// As [`RotatingLog::restamp`].
    pub fn restamp_with(&mut self, stamp: &restamp::Stamp) -> Result<usize, LogError> {
        if self.failed {
            return Err(LogError::Refused { path: self.path() });
        }
        if self.sink.bytes() == 0 {
            return Ok(0); // nothing written yet, not even a header
        }
        let path = self.path();
        self.sync().map_err(io_error("sync", &path))?;
        let tmp = path.with_extension("restamp");
        let err = |source: Box<dyn std::error::Error + Send + Sync>| LogError::Restamp {
            path: path.clone(),
            source,
        };
        let stamped = match self.format {
            LogFormat::Csv => restamp::csv(&path, &tmp, stamp),
            LogFormat::JsonLines => restamp::json_lines(&path, &tmp, stamp),
        }
        .map_err(err)?;
        std::fs::rename(&tmp, &path).map_err(|e| err(e.into()))?;
        // Go on appending to the new file (no second header).
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| err(e.into()))?;
        let bytes = f.metadata().map(|m| m.len()).unwrap_or(0);
        self.sink = Self::sink_for(self.format, f, bytes, false);
        Ok(stamped)
    }

    /// Flushes and fsyncs the current file.
    ///
    /// # Errors
    /// The OS error.
    pub fn sync(&mut self) -> std::io::Result<()> {
        if self.failed {
            return Ok(());
        }
        self.sink.flush()?;
        self.sink.file().sync_data()
    }

    /// The files kept, oldest first.
    pub fn files(&self) -> Vec<std::path::PathBuf> {
        (self.index.saturating_sub(self.max_files - 1)..=self.index)
            .map(|i| self.dir.join(file_name(&self.stem, i, self.format)))
            .filter(|p| p.exists())
            .collect()
    }
}

#[cfg(test)]
mod rotation_tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Rec {
        frame: u64,
        x: f32,
    }

    #[test]
    fn rotation_keeps_the_newest_files_each_with_a_header() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = RotatingLog::create(dir.path(), "frames", 2048, 3).unwrap();
        for i in 0..2000u64 {
            w.write(&Rec {
                frame: i,
                x: i as f32 * 0.5,
            })
            .unwrap();
        }
        w.sync().unwrap();
        let files = w.files();
        assert_eq!(files.len(), 3, "{files:?}");
        let on_disk = std::fs::read_dir(dir.path()).unwrap().count();
        assert_eq!(on_disk, 3, "older files deleted");
        let mut frames = Vec::new();
        for f in &files {
            assert!(std::fs::metadata(f).unwrap().len() <= 2048 + 64);
            let (rows, partial) = read_csv_log(f).unwrap();
            assert!(!partial);
            frames.extend(rows.iter().map(|r| r[0].parse::<u64>().unwrap()));
        }
        assert_eq!(*frames.last().unwrap(), 1999, "the newest record is kept");
        assert!(
            frames.windows(2).all(|w| w[1] == w[0] + 1),
            "contiguous, in order"
        );
    }
}

#[cfg(test)]
mod restamp_tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Rec {
        t_us: i64,
        x: f32,
        pixhawk_us: Option<i64>,
    }

    #[test]
    fn records_before_the_sync_are_stamped_and_later_ones_appended_after_them() {
        let dir = tempfile::tempdir().unwrap();
        let mut w = RotatingLog::create(dir.path(), "frames", 1 << 20, 3).unwrap();
        for i in 0..10 {
            w.write(&Rec {
                t_us: i * 1000,
                x: 1.5,
                pixhawk_us: None,
            })
            .unwrap();
        }
        assert_eq!(w.restamp("t_us", "pixhawk_us", 3400.0).unwrap(), 10);
        for i in 10..13 {
            w.write(&Rec {
                t_us: i * 1000,
                x: 1.5,
                pixhawk_us: Some(i * 1000 - 3400),
            })
            .unwrap();
        }
        w.sync().unwrap();
        let (rows, partial) = read_csv_log(&dir.path().join("frames.csv")).unwrap();
        assert!(!partial);
        assert_eq!(rows.len(), 13, "nothing dropped, one header");
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(&r[0], (i * 1000).to_string().as_str());
            assert_eq!(
                &r[2],
                (i as i64 * 1000 - 3400).to_string().as_str(),
                "row {i}"
            );
        }
        assert!(!dir.path().join("frames.restamp").exists());
    }
}

#[cfg(test)]
mod full_disk_tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Rec {
        frame: u64,
        note: &'static str,
    }

    #[test]
    fn after_a_write_error_records_are_refused_then_a_new_file_resumes_the_log() {
        // /dev/full fails every write with ENOSPC: point the first file at it.
        let dir = tempfile::tempdir().unwrap();
        if std::os::unix::fs::symlink("/dev/full", dir.path().join("frames.csv")).is_err()
            || !Path::new("/dev/full").exists()
        {
            return;
        }
        let mut w = RotatingLog::create(dir.path(), "frames", 1 << 20, 3).unwrap();
        let mut results = Vec::new();
        let mut errors = Vec::new();
        for i in 0..RETRY_EVERY + 5 {
            let r = w.write(&Rec {
                frame: i,
                note: "x",
            });
            results.push(r.is_ok());
            errors.extend(r.err());
        }
        assert!(!results[0], "the full disk is reported");
        // The cause is kept: the OS error under the CSV writer's, then refusals naming the file.
        let first = crate::config::chain(&errors[0]);
        assert!(
            first.contains("frames.csv") && first.contains("No space left"),
            "{first}"
        );
        assert!(
            matches!(errors[1], LogError::Refused { .. }),
            "{:?}",
            errors[1]
        );
        let first_ok = results.iter().position(|&ok| ok).expect("logging resumed");
        assert_eq!(
            first_ok as u64, RETRY_EVERY,
            "a new file after RETRY_EVERY refusals"
        );
        assert!(results[first_ok..].iter().all(|&ok| ok));
        w.sync().unwrap();
        let (rows, partial) = read_csv_log(&dir.path().join("frames.1.csv")).unwrap();
        assert!(!partial);
        assert_eq!(rows.len(), 5);
        assert_eq!(&rows[0][0], RETRY_EVERY.to_string().as_str());
    }
}

#[cfg(test)]
mod json_lines_tests {
    use super::*;

    #[derive(serde::Serialize)]
    struct Rec {
        t_us: i64,
        pixhawk_us: Option<i64>,
    }

    #[test]
    fn json_lines_rotate_and_restamp_like_csv() {
        let dir = tempfile::tempdir().unwrap();
        let mut w =
            RotatingLog::create_as(LogFormat::JsonLines, dir.path(), "frames", 1024, 5).unwrap();
        for i in 0..5 {
            w.write(&Rec {
                t_us: i * 10,
                pixhawk_us: None,
            })
            .unwrap();
        }
        assert_eq!(w.restamp("t_us", "pixhawk_us", 5.0).unwrap(), 5);
        w.write(&Rec {
            t_us: 50,
            pixhawk_us: Some(45),
        })
        .unwrap();
        for i in 6..100 {
            w.write(&Rec {
                t_us: i * 10,
                pixhawk_us: Some(i * 10 - 5),
            })
            .unwrap();
        }
        w.sync().unwrap();
        let files = w.files();
        assert!(files.len() > 1, "rotated: {files:?}");
        let mut all = Vec::new();
        for f in &files {
            for l in std::fs::read_to_string(f).unwrap().lines() {
                all.push(serde_json::from_str::<serde_json::Value>(l).unwrap());
            }
        }
        assert_eq!(all.len(), 100);
        for (i, v) in all.iter().enumerate() {
            assert_eq!(v["pixhawk_us"].as_i64(), Some(i as i64 * 10 - 5), "{v}");
        }
    }
}
