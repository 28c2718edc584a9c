//! `balltrack config check FILE`: validates a configuration and reports every problem with its key.

use anyhow::Result;
use balltrack::config::Config;
use clap::{Args, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct ConfigArgs {
    #[command(subcommand)]
    pub action: ConfigAction,
}

#[derive(Subcommand, Debug)]
pub enum ConfigAction {
    /// Validate a configuration file and report every problem with its key.
    Check {
        /// The file.
        file: PathBuf,
    },
}

pub fn config(args: &ConfigArgs) -> Result<ExitCode> {
    let ConfigAction::Check { file } = &args.action;
    let c = Config::load(file).map_err(anyhow::Error::msg)?;
    let p = c.problems();
    if p.is_empty() {
        println!("{}: ok", file.display());
        Ok(ExitCode::SUCCESS)
    } else {
        for line in &p {
            println!("{}: {line}", file.display());
        }
        Ok(ExitCode::from(1))
    }
}
