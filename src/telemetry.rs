//! Reading logs back after a crash: a CSV log cut at any byte (power loss, SIGKILL mid-write) reads up
//! to its last complete record; the partial one is dropped and reported.

use std::path::Path;

/// The records of a CSV log and whether a partial last record was dropped.
///
/// # Errors
/// A message when the file cannot be read or a complete record does not parse.
pub fn read_csv_log(path: &Path) -> Result<(Vec<csv::StringRecord>, bool), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let complete = bytes
        .iter()
        .rposition(|&b| b == b'\n')
        .map(|i| i + 1)
        .unwrap_or(0);
    let partial = complete < bytes.len();
    let mut r = csv::ReaderBuilder::new()
        .has_headers(true)
        .from_reader(&bytes[..complete]);
    let rows: Result<Vec<_>, _> = r.records().collect();
    rows.map(|v| (v, partial))
        .map_err(|e| format!("{}: {e}", path.display()))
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

/// A CSV log that starts a new file (with its own header) when the current one passes `max_bytes`,
/// and deletes the oldest files beyond `max_files`, so a long day of flights cannot fill the card.
/// Files are `STEM.csv`, then `STEM.1.csv`, `STEM.2.csv`, ...
pub struct RotatingCsv {
    dir: std::path::PathBuf,
    stem: String,
    max_bytes: u64,
    max_files: usize,
    index: usize,
    writer: csv::Writer<Counting<std::io::BufWriter<std::fs::File>>>,
    /// Set when a write failed (disk full): records are refused, and a new file is tried every
    /// [`RETRY_EVERY`] records, so logging resumes by itself once there is room again.
    failed: bool,
    refused: u64,
}

/// Records refused between attempts to start a new file after a write error (about a second of frames).
pub const RETRY_EVERY: u64 = 30;

fn file_name(stem: &str, i: usize) -> String {
    if i == 0 {
        format!("{stem}.csv")
    } else {
        format!("{stem}.{i}.csv")
    }
}

impl RotatingCsv {
    /// Creates `dir/STEM.csv`.
    ///
    /// # Errors
    /// The OS error, naming the file.
    pub fn create(
        dir: &Path,
        stem: &str,
        max_bytes: u64,
        max_files: usize,
    ) -> Result<Self, String> {
        let writer = Self::open(dir, stem, 0)?;
        Ok(RotatingCsv {
            dir: dir.to_path_buf(),
            stem: stem.into(),
            max_bytes: max_bytes.max(1024),
            max_files: max_files.max(1),
            index: 0,
            writer,
            failed: false,
            refused: 0,
        })
    }

    fn open(
        dir: &Path,
        stem: &str,
        i: usize,
    ) -> Result<csv::Writer<Counting<std::io::BufWriter<std::fs::File>>>, String> {
        let p = dir.join(file_name(stem, i));
        let f =
            std::fs::File::create(&p).map_err(|e| format!("cannot create {}: {e}", p.display()))?;
        // A small csv buffer, so the byte count (taken below it) stays close to what is in the file.
        Ok(csv::WriterBuilder::new()
            .buffer_capacity(256)
            .from_writer(Counting {
                inner: std::io::BufWriter::new(f),
                bytes: 0,
            }))
    }

    /// Appends a record (rotating first when the file is full).
    ///
    /// After a write error (a full disk) the file is left as it is: everything synced before stays
    /// readable, and a record cut by the error is its last line, which [`read_csv_log`] drops. Records
    /// are then refused (an error each, for the caller to count) and a new file, with its own header,
    /// is tried every [`RETRY_EVERY`] records, so logging resumes once there is room again.
    ///
    /// # Errors
    /// The write error, or that the record was refused while the disk is full.
    pub fn write<T: serde::Serialize>(&mut self, rec: &T) -> Result<(), String> {
        if self.failed {
            self.refused += 1;
            if self.refused % RETRY_EVERY != 0 {
                return Err("log disk full: record not written".into());
            }
            self.rotate()?;
            self.failed = false;
        } else if self.writer.get_ref().bytes >= self.max_bytes {
            if let Err(e) = self.sync() {
                self.failed = true;
                return Err(e.to_string());
            }
            self.rotate()?;
        }
        // Serialise, then make sure the whole record reached the file buffer: a record is either
        // written whole or marks the file as failed.
        let r = self
            .writer
            .serialize(rec)
            .and_then(|_| Ok(self.writer.flush()?));
        if let Err(e) = r {
            self.failed = true;
            return Err(e.to_string());
        }
        Ok(())
    }

    /// Starts the next file (deleting the oldest beyond the limit).
    fn rotate(&mut self) -> Result<(), String> {
        let next = Self::open(&self.dir, &self.stem, self.index + 1)?;
        self.index += 1;
        // Dropping the old writer flushes what it still holds (a record cut by a full disk is then
        // completed if there is room again, or stays the file's cut last line).
        drop(std::mem::replace(&mut self.writer, next));
        if self.index >= self.max_files {
            let _ = std::fs::remove_file(
                self.dir
                    .join(file_name(&self.stem, self.index - self.max_files)),
            );
        }
        Ok(())
    }

    /// Fills column `dst` of every record of the current file that has it empty with `src - zero`
    /// (integer µs): the records written before the Pixhawk time was known, stamped once it is. The
    /// file is rewritten beside itself, fsynced and renamed over the original, so a crash leaves
    /// either the old or the new file, whole. Returns the records stamped.
    ///
    /// # Errors
    /// A missing column, or the I/O error (the original file is then untouched).
    pub fn restamp(&mut self, src: &str, dst: &str, zero: f64) -> Result<usize, String> {
        if self.failed {
            return Err("log disk full: not restamped".into());
        }
        if self.writer.get_ref().bytes == 0 {
            return Ok(0); // nothing written yet, not even the header
        }
        self.sync().map_err(|e| e.to_string())?;
        let path = self.dir.join(file_name(&self.stem, self.index));
        let tmp = path.with_extension("restamp");
        let err = |e: &dyn std::fmt::Display| format!("restamping {}: {e}", path.display());
        let mut rd = csv::ReaderBuilder::new()
            .flexible(true)
            .from_path(&path)
            .map_err(|e| err(&e))?;
        let headers = rd.headers().map_err(|e| err(&e))?.clone();
        let col = |name: &str| {
            headers
                .iter()
                .position(|h| h == name)
                .ok_or_else(|| err(&format!("no column {name}")))
        };
        let (si, di) = (col(src)?, col(dst)?);
        let mut w = csv::Writer::from_path(&tmp).map_err(|e| err(&e))?;
        w.write_record(&headers).map_err(|e| err(&e))?;
        let mut stamped = 0;
        for rec in rd.records() {
            // A record cut by a crash or a full disk can only be the last: stop there.
            let Ok(rec) = rec else { break };
            if rec.len() != headers.len() {
                break;
            }
            let mut fields: Vec<String> = rec.iter().map(str::to_string).collect();
            if fields[di].is_empty() {
                if let Ok(t) = fields[si].parse::<f64>() {
                    fields[di] = format!("{}", (t - zero).round() as i64);
                    stamped += 1;
                }
            }
            w.write_record(&fields).map_err(|e| err(&e))?;
        }
        let file = w.into_inner().map_err(|e| err(&e.error()))?;
        file.sync_all().map_err(|e| err(&e))?;
        drop(file);
        std::fs::rename(&tmp, &path).map_err(|e| err(&e))?;
        // Go on appending to the new file (no second header).
        let f = std::fs::OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(|e| err(&e))?;
        let bytes = f.metadata().map(|m| m.len()).unwrap_or(0);
        self.writer = csv::WriterBuilder::new()
            .buffer_capacity(256)
            .has_headers(false)
            .from_writer(Counting {
                inner: std::io::BufWriter::new(f),
                bytes,
            });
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
        self.writer.flush()?;
        self.writer.get_ref().inner.get_ref().sync_data()
    }

    /// The files kept, oldest first.
    pub fn files(&self) -> Vec<std::path::PathBuf> {
        (self.index.saturating_sub(self.max_files - 1)..=self.index)
            .map(|i| self.dir.join(file_name(&self.stem, i)))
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
        let mut w = RotatingCsv::create(dir.path(), "frames", 2048, 3).unwrap();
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
        let mut w = RotatingCsv::create(dir.path(), "frames", 1 << 20, 3).unwrap();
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
        let mut w = RotatingCsv::create(dir.path(), "frames", 1 << 20, 3).unwrap();
        let mut results = Vec::new();
        for i in 0..RETRY_EVERY + 5 {
            results.push(
                w.write(&Rec {
                    frame: i,
                    note: "x",
                })
                .is_ok(),
            );
        }
        assert!(!results[0], "the full disk is reported");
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
