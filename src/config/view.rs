//! The `[view]` section: the web view of `run` (served by `crate::view`).

use serde::{Deserialize, Serialize};

/// The `[view]` section of `run`'s config: the web view.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ViewConfig {
    /// Serve the page (off by default).
    pub enabled: bool,
    /// The address and port to listen on, e.g. `"0.0.0.0:8080"` (every interface) or
    /// `"192.168.7.2:8080"` (the USB gadget only).
    pub listen: String,
    /// At most this many pages open at once; more get `503`.
    pub max_viewers: usize,
}

impl Default for ViewConfig {
    fn default() -> Self {
        ViewConfig {
            enabled: false,
            listen: "0.0.0.0:8080".into(),
            max_viewers: 4,
        }
    }
}

/// The largest `max_viewers` accepted (each open page costs the board a few encodes a second).
pub const MAX_VIEWERS_LIMIT: usize = 16;

impl ViewConfig {
    /// Checks the section (only when enabled).
    ///
    /// # Errors
    /// [`ViewConfigError`], naming the key.
    pub fn validate(&self) -> Result<(), ViewConfigError> {
        if !self.enabled {
            return Ok(());
        }
        if let Err(source) = self.listen.parse::<std::net::SocketAddr>() {
            let listen = self.listen.clone();
            return Err(ViewConfigError::Listen { listen, source });
        }
        if !(1..=MAX_VIEWERS_LIMIT).contains(&self.max_viewers) {
            return Err(ViewConfigError::MaxViewers(self.max_viewers));
        }
        Ok(())
    }
}

/// A `[view]` setting that cannot be used; the message starts with its key.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ViewConfigError {
    /// Not an address and port.
    #[error("view.listen = {listen:?}: not an address and port such as \"0.0.0.0:8080\"")]
    Listen {
        /// The setting.
        listen: String,
        /// What the parser said.
        source: std::net::AddrParseError,
    },
    /// Too few or too many viewers.
    #[error("view.max_viewers = {0}: must be 1..={MAX_VIEWERS_LIMIT}")]
    MaxViewers(usize),
}

#[cfg(test)]
mod config_tests {
    use super::*;

    #[test]
    fn the_view_is_off_by_default_and_a_bad_section_is_refused_with_its_key() {
        let c: ViewConfig = toml::from_str("").unwrap();
        assert!(!c.enabled && c.validate().is_ok());
        let bad: ViewConfig = toml::from_str("enabled = true\nlisten = \"8080\"").unwrap();
        let e = bad.validate().unwrap_err();
        assert!(matches!(e, ViewConfigError::Listen { .. }), "{e}");
        assert!(e.to_string().contains("view.listen"));
        let many: ViewConfig = toml::from_str("enabled = true\nmax_viewers = 0").unwrap();
        let e = many.validate().unwrap_err();
        assert_eq!(e, ViewConfigError::MaxViewers(0));
        assert!(e.to_string().contains("view.max_viewers"));
        assert!(toml::from_str::<ViewConfig>("port = 1").is_err());
    }

    /// The section was called `[live]` before it was `[view]`: a file of then still loads.
    #[test]
    fn the_old_section_name_still_configures_the_view() {
        let c: crate::config::Config =
            toml::from_str("[live]\nenabled = true\nmax_viewers = 2\n").unwrap();
        assert!(c.view.enabled);
        assert_eq!(c.view.max_viewers, 2);
    }
}
