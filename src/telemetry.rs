//! Reading logs back after a crash: a CSV log cut at any byte (power loss, SIGKILL mid-write) reads up
//! to its last complete record; the partial one is dropped and reported.

use std::path::Path;

/// The records of a CSV log and whether a partial last record was dropped.
///
/// # Errors
/// A message when the file cannot be read or a complete record does not parse.
pub fn read_csv_log(path: &Path) -> Result<(Vec<csv::StringRecord>, bool), String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let complete = bytes.iter().rposition(|&b| b == b'\n').map(|i| i + 1).unwrap_or(0);
    let partial = complete < bytes.len();
    let mut r = csv::ReaderBuilder::new().has_headers(true).from_reader(&bytes[..complete]);
    let rows: Result<Vec<_>, _> = r.records().collect();
    rows.map(|v| (v, partial)).map_err(|e| format!("{}: {e}", path.display()))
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
            assert_eq!(partial, !full[..cut].is_empty() && !full[..cut].ends_with('\n'), "cut {cut}");
            for (i, r) in rows.iter().enumerate() {
                assert_eq!(&r[0], i.to_string().as_str());
            }
        }
    }
}
