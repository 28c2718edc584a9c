//! Stamping the records written before the Pixhawk time was known: a log file read back, the
//! empty time field of each record filled, written beside the original (the caller renames it over).

use std::error::Error;
use std::path::Path;

type Failure = Box<dyn Error + Send + Sync>;

/// What a restamp fills in.
#[derive(Debug, Clone, Copy)]
pub struct Stamp<'a> {
    /// The field the time comes from (the frames' or the monotonic clock, µs).
    pub src: &'a str,
    /// The field filled with `src - zero`, rounded to the µs, where it is empty.
    pub dst: &'a str,
    /// The Pixhawk's time zero on `src`'s clock, µs.
    pub zero: f64,
    /// A field (when the log has it) that says where `dst` came from, and its value, set where it
    /// is empty on every record stamped.
    pub mark: Option<(&'a str, &'a str)>,
}

impl Stamp<'_> {
    fn time(&self, src: f64) -> i64 {
        (src - self.zero).round() as i64
    }
}

/// The CSV log at `path`, stamped, into `tmp` (synced); returns the records stamped. A record cut
/// by a crash or a full disk can only be the last: it ends the copy.
pub(super) fn csv(path: &Path, tmp: &Path, s: &Stamp) -> Result<usize, Failure> {
    let mut rd = csv::ReaderBuilder::new().flexible(true).from_path(path)?;
    let headers = rd.headers()?.clone();
    let find = |name: &str| headers.iter().position(|h| h == name);
    let col = |name: &str| find(name).ok_or_else(|| format!("no column {name}"));
    let (si, di) = (col(s.src)?, col(s.dst)?);
    let mark = s.mark.and_then(|(name, value)| Some((find(name)?, value)));
    let mut w = csv::Writer::from_path(tmp)?;
    w.write_record(&headers)?;
    let mut n = 0;
    for rec in rd.records() {
        let Ok(rec) = rec else { break };
        if rec.len() != headers.len() {
            break;
        }
        let mut fields: Vec<String> = rec.iter().map(str::to_string).collect();
        if fields[di].is_empty() {
            if let Ok(t) = fields[si].parse::<f64>() {
                fields[di] = s.time(t).to_string();
                n += 1;
                if let Some((mi, value)) = mark.filter(|&(mi, _)| fields[mi].is_empty()) {
                    fields[mi] = value.to_string();
                }
            }
        }
        w.write_record(&fields)?;
    }
    let f = w.into_inner().map_err(|e| e.into_error())?;
    f.sync_all()?;
    Ok(n)
}

/// The JSON-lines log at `path`, stamped, into `tmp` (synced); returns the records stamped. Only
/// whole lines: a cut last line is dropped here as a reader would drop it. The mark goes only into
/// records that have its field (null).
pub(super) fn json_lines(path: &Path, tmp: &Path, s: &Stamp) -> Result<usize, Failure> {
    use std::io::Write;
    let text = std::fs::read_to_string(path)?;
    let mut out = Vec::with_capacity(text.len() + 64);
    let mut n = 0;
    for line in text.split_inclusive('\n').filter(|l| l.ends_with('\n')) {
        let mut v: serde_json::Value = serde_json::from_str(line)?;
        let t = v.get(s.src).and_then(|t| t.as_f64());
        if let (Some(obj), Some(t)) = (v.as_object_mut(), t) {
            if obj.get(s.dst).is_none_or(|d| d.is_null()) {
                obj.insert(s.dst.into(), s.time(t).into());
                n += 1;
                if let Some((name, value)) = s.mark {
                    if let Some(m) = obj.get_mut(name).filter(|m| m.is_null()) {
                        *m = value.into();
                    }
                }
            }
        }
        serde_json::to_writer(&mut out, &v)?;
        out.push(b'\n');
    }
    let mut f = std::fs::File::create(tmp)?;
    f.write_all(&out)?;
    f.sync_all()?;
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    const LED: Stamp = Stamp {
        src: "t_us",
        dst: "pixhawk_us",
        zero: 1000.0,
        mark: Some(("pixhawk_source", "led")),
    };

    #[test]
    fn csv_records_stamped_get_the_mark_and_the_others_keep_theirs() {
        let dir = tempfile::tempdir().unwrap();
        let (path, tmp) = (dir.path().join("f.csv"), dir.path().join("f.tmp"));
        let text = "t_us,pixhawk_us,pixhawk_source\n5000,,\n6000,77,timesync\n7000,,\n8000,9";
        std::fs::write(&path, text).unwrap();
        assert_eq!(csv(&path, &tmp, &LED).unwrap(), 2);
        let out = std::fs::read_to_string(&tmp).unwrap();
        // The cut last record is left out, as a reader would leave it.
        let want =
            "t_us,pixhawk_us,pixhawk_source\n5000,4000,led\n6000,77,timesync\n7000,6000,led\n";
        assert_eq!(out, want);
    }

    #[test]
    fn without_the_mark_column_only_the_time_is_stamped() {
        let dir = tempfile::tempdir().unwrap();
        let (path, tmp) = (dir.path().join("l.csv"), dir.path().join("l.tmp"));
        std::fs::write(&path, "t_us,pixhawk_us\n1500,\n").unwrap();
        assert_eq!(csv(&path, &tmp, &LED).unwrap(), 1);
        assert_eq!(
            std::fs::read_to_string(&tmp).unwrap(),
            "t_us,pixhawk_us\n1500,500\n"
        );
    }

    #[test]
    fn json_lines_get_the_mark_only_where_the_field_is_there_and_null() {
        let dir = tempfile::tempdir().unwrap();
        let (path, tmp) = (dir.path().join("f.jsonl"), dir.path().join("f.tmp"));
        let lines = [
            r#"{"t_us":2000,"pixhawk_us":null,"pixhawk_source":null}"#,
            r#"{"t_us":3000,"pixhawk_us":null}"#,
            r#"{"t_us":4000,"pixhawk_us":5,"pixhawk_source":"timesync"}"#,
        ];
        std::fs::write(&path, lines.join("\n") + "\n").unwrap();
        assert_eq!(json_lines(&path, &tmp, &LED).unwrap(), 2);
        let out: Vec<serde_json::Value> = std::fs::read_to_string(&tmp)
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        assert_eq!(out[0]["pixhawk_us"], 1000);
        assert_eq!(out[0]["pixhawk_source"], "led");
        assert_eq!(out[1]["pixhawk_us"], 2000);
        assert!(out[1].get("pixhawk_source").is_none());
        assert_eq!(out[2]["pixhawk_source"], "timesync");
    }
}
