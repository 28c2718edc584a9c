//! The `[live]` section: the web view of `run` (served by `crate::view`).

use serde::{Deserialize, Serialize};

/// The `[live]` section of `run`'s config: the web view.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiveViewConfig {
    /// Serve the page (off by default).
    pub enabled: bool,
    /// The address and port to listen on, e.g. `"0.0.0.0:8080"` (every interface) or
    /// `"192.168.7.2:8080"` (the USB gadget only).
    pub listen: String,
    /// At most this many pages open at once; more get `503`.
    pub max_viewers: usize,
}

impl Default for LiveViewConfig {
    fn default() -> Self {
        LiveViewConfig {
            enabled: false,
            listen: "0.0.0.0:8080".into(),
            max_viewers: 4,
        }
    }
}

/// The largest `max_viewers` accepted (each open page costs the board a few encodes a second).
pub const MAX_VIEWERS_LIMIT: usize = 16;

impl LiveViewConfig {
    /// Checks the section (only when enabled).
    ///
    /// # Errors
    /// [`LiveViewConfigError`], naming the key.
    pub fn validate(&self) -> Result<(), LiveViewConfigError> {
        if !self.enabled {
            return Ok(());
        }
        if let Err(source) = self.listen.parse::<std::net::SocketAddr>() {
            let listen = self.listen.clone();
            return Err(LiveViewConfigError::Listen { listen, source });
        }
        if !(1..=MAX_VIEWERS_LIMIT).contains(&self.max_viewers) {
            return Err(LiveViewConfigError::MaxViewers(self.max_viewers));
        }
        Ok(())
    }
}

/// A `[live]` setting that cannot be used; the message starts with its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LiveViewConfigError {
    /// Not an address and port.
    #[error("live.listen = {listen:?}: not an address and port such as \"0.0.0.0:8080\"")]
    Listen {
        /// The setting.
        listen: String,
        /// What the parser said.
        source: std::net::AddrParseError,
    },
    /// Too few or too many viewers.
    #[error("live.max_viewers = {0}: must be 1..={MAX_VIEWERS_LIMIT}")]
    MaxViewers(usize),
}

#[cfg(test)]
mod config_tests {
    use super::*;

    #[test]
    fn the_view_is_off_by_default_and_a_bad_section_is_refused_with_its_key() {
        let c: LiveViewConfig = toml::from_str("").unwrap();
        assert!(!c.enabled && c.validate().is_ok());
        let bad: LiveViewConfig = toml::from_str("enabled = true\nlisten = \"8080\"").unwrap();
        let e = bad.validate().unwrap_err();
        assert!(matches!(e, LiveViewConfigError::Listen { .. }), "{e}");
        assert!(e.to_string().contains("live.listen"));
        let many: LiveViewConfig = toml::from_str("enabled = true\nmax_viewers = 0").unwrap();
        let e = many.validate().unwrap_err();
        assert_eq!(e, LiveViewConfigError::MaxViewers(0));
        assert!(e.to_string().contains("live.max_viewers"));
        assert!(toml::from_str::<LiveViewConfig>("port = 1").is_err());
    }
}
