//! `balltrack config check FILE`: validates a configuration, lists every path it will use (resolved,
//! and whether it exists) and reports every problem with its key, judged against this build.

use anyhow::Result;
use balltrack::config::{chain, Config, PathSetting};
use clap::{Args, Subcommand};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct ConfigArgs {
    #[command(subcommand)]
    pub action: ConfigAction,
}

#[derive(Subcommand, Debug)]
pub enum ConfigAction {
    /// Validate a configuration file: list every path it uses, resolved (a relative path written in
    /// the file is relative to the file's directory), with whether it exists, and report every
    /// problem with its key.
    Check {
        /// The file.
        file: PathBuf,
    },
}

pub fn config(args: &ConfigArgs) -> Result<ExitCode> {
    let ConfigAction::Check { file } = &args.action;
    let loaded = Config::load_report(file)?;
    println!("{}: paths:", file.display());
    for p in &loaded.paths {
        println!("  {}", describe(p));
    }
    // Every problem of the file in one report: unknown keys first, then the values of the rest.
    let mut problems = loaded.unknown;
    problems.extend(loaded.config.problems());
    if problems.is_empty() {
        println!("{}: ok", file.display());
        Ok(ExitCode::SUCCESS)
    } else {
        for p in &problems {
            println!("{}: {}", file.display(), chain(p));
        }
        Ok(ExitCode::from(1))
    }
}

/// `key = path (written in the file | default), exists | missing`, with a relative default shown
/// joined to the working directory.
fn describe(p: &PathSetting) -> String {
    let shown = if !p.written && p.path.is_relative() {
        let cwd = std::env::current_dir().unwrap_or_else(|_| PathBuf::from("."));
        format!(
            "{} (default, relative to the working directory: {})",
            p.path.display(),
            cwd.join(&p.path).display()
        )
    } else if p.written {
        p.path.display().to_string()
    } else {
        format!("{} (default)", p.path.display())
    };
    format!("{} = {shown}: {}", p.key, existence(p.key, &p.path))
}

fn existence(key: &str, path: &Path) -> &'static str {
    match (path.exists(), key) {
        (true, _) => "exists",
        (false, "log.dir") => "missing (created at start)",
        (false, _) => "MISSING",
    }
}
