//! The `balltrack` command line.
use std::process::ExitCode;

mod cli;

fn main() -> ExitCode {
    match cli::run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("balltrack: error: {e:#}");
            ExitCode::from(2)
        }
    }
}
