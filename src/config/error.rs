//! What can be wrong with a configuration: a file that cannot be read or parsed ([`ConfigError`]),
//! and a value that parses but cannot be used ([`Problem`], one per key).

use std::path::PathBuf;

/// A configuration, model or table file that cannot be read or used. Each names the file; the
/// cause is kept as the error's source.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read {what} {path}")]
    Read {
        /// What the file is (`config`, `colour table file`).
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A device, a directory or a huge file where a small regular file was expected.
    #[error("{what} {path} is not a regular file of at most {max_mib} MiB")]
    NotASmallFile {
        /// What the file is.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// The size limit.
        max_mib: u64,
    },
    /// The config file is not UTF-8 text.
    #[error("config {path} is not UTF-8 text")]
    NotText {
        /// The file.
        path: PathBuf,
        /// Where the bytes stop being UTF-8.
        source: std::string::FromUtf8Error,
    },
    /// The config file is not valid TOML, or a key or value is not one the config has.
    #[error("config {path}")]
    Parse {
        /// The file.
        path: PathBuf,
        /// The parser's message, with the key, line and column.
        source: Box<toml::de::Error>,
    },
    /// The colour model could not be loaded (its error names the file).
    #[error("colour model")]
    Model(#[source] crate::vision::svm::ModelError),
    /// The colour table file is not one for this model.
    #[error("colour table file {path}")]
    Table {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        source: crate::vision::lut::TableFileError,
    },
    /// The config file parsed but has problems (listed one a line, each under its key).
    #[error("{} has problems:\n  {}", .path.display(), one_a_line(.problems))]
    Problems {
        /// The file.
        path: PathBuf,
        /// Every problem.
        problems: Vec<Problem>,
    },
}

/// The problems with their causes, one a line, indented as under a heading.
fn one_a_line(problems: &[Problem]) -> String {
    let lines: Vec<String> = problems.iter().map(|p| chain(p)).collect();
    lines.join("\n  ")
}

/// One thing wrong with a configuration that parsed, under the key it is about.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct Problem {
    /// The key (`camera.width`, `pan_servo`, `model`); the message starts with it.
    pub key: String,
    /// What is wrong, starting with the key.
    pub message: String,
    /// The error behind it, when there is one (a model file that does not load).
    #[source]
    pub source: Option<Box<dyn std::error::Error + Send + Sync>>,
}

impl Problem {
    /// A problem with `key`; the message is prefixed with the key unless it already starts with it.
    pub fn new(key: &str, message: impl Into<String>) -> Self {
        let message = message.into();
        let message = if message.starts_with(key) {
            message
        } else {
            format!("{key}: {message}")
        };
        Problem {
            key: key.into(),
            message,
            source: None,
        }
    }

    /// The problem a section's own check reports: an error whose message starts with the key
    /// (`detector.close_px must be > 0`), kept as the source.
    pub fn of(e: impl std::error::Error + Send + Sync + 'static) -> Self {
        Problem::from(e.to_string()).caused_by(e)
    }

    /// The same problem, caused by `source`.
    pub fn caused_by(mut self, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        self.source = Some(Box::new(source));
        self
    }
}

impl From<String> for Problem {
    /// A message from a section's own validation (`detector.close_px must be > 0`): the key is
    /// what it starts with, up to the first space, colon or `=`.
    fn from(message: String) -> Self {
        let end = message.find([' ', ':', '=']).unwrap_or(message.len());
        let key = message[..end].to_string();
        Problem {
            key,
            message,
            source: None,
        }
    }
}

/// The error and its causes joined by ": ", leaving out a cause the text before it already shows.
pub fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut out = e.to_string();
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !out.contains(&text) {
            out.push_str(": ");
            out.push_str(&text);
        }
        cause = c.source();
    }
    out
}
