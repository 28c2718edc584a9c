//! The run's log directory, `log.dir/run-NNNN`: made at start, and taken back when the start fails
//! before anything was logged, together with the parents of it that the start had to make (a
//! `logs/` that did not exist before the run does not stay behind, empty).

use anyhow::{bail, Context, Result};
use std::path::{Path, PathBuf};

/// Run directories are `run-0001` .. `run-99999`.
const MAX_RUNS: u32 = 100_000;

/// A run directory just made, and the directories made for it.
#[derive(Debug)]
pub struct RunDir {
    path: PathBuf,
    /// The parents of `path` that did not exist before, innermost first.
    made_parents: Vec<PathBuf>,
}

impl RunDir {
    /// Makes the next free `run-NNNN` under `base`, and `base` itself when it is missing.
    ///
    /// # Errors
    /// When `base` cannot be made, or every run number is taken.
    pub fn create(base: &Path) -> Result<RunDir> {
        let made_parents: Vec<PathBuf> = base
            .ancestors()
            .filter(|a| !a.as_os_str().is_empty())
            .take_while(|a| !a.exists())
            .map(Path::to_path_buf)
            .collect();
        std::fs::create_dir_all(base)
            .with_context(|| format!("creating log directory {}", base.display()))?;
        for i in 1..MAX_RUNS {
            let path = base.join(format!("run-{i:04}"));
            if std::fs::create_dir(&path).is_ok() {
                return Ok(RunDir { path, made_parents });
            }
        }
        // Every number taken: `base` was there before, so nothing was made.
        bail!("no free run directory under {}", base.display())
    }

    /// The directory.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Takes back a run that never started (its start failed before the first frame): the run
    /// directory with the empty logs its parts opened, then the parents made for it while empty.
    /// Nothing else is there: the directory was made by this run, under a number no other run took.
    pub fn abandon(self) {
        if std::fs::remove_dir_all(&self.path).is_ok() {
            for dir in &self.made_parents {
                if std::fs::remove_dir(dir).is_err() {
                    return;
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_abandoned_run_takes_back_only_what_it_made() {
        let t = tempfile::tempdir().unwrap();
        let base = t.path().join("var/log/balltrack");
        let run = RunDir::create(&base).unwrap();
        assert!(run.path().ends_with("run-0001") && run.path().is_dir());
        // The empty logs the parts opened before the start failed go with it.
        std::fs::write(run.path().join("frames.csv"), "").unwrap();
        run.abandon();
        assert!(
            !t.path().join("var").exists(),
            "the parents it made are gone"
        );
        // A log directory that was there stays, with its earlier runs; numbers go on.
        std::fs::create_dir_all(base.join("run-0001")).unwrap();
        std::fs::write(base.join("run-0001/frames.csv"), "t_us\n").unwrap();
        let run = RunDir::create(&base).unwrap();
        assert!(run.path().ends_with("run-0002"));
        run.abandon();
        assert!(base.join("run-0001/frames.csv").is_file() && !base.join("run-0002").exists());
    }
}
