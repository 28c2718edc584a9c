//! The web view: what the tracker sees, in a browser on the field (issue 22). Not to be confused
//! with [`crate::live`], which is the live *camera* as a frame source.
//!
//! `[live] enabled = true` in `run`'s config starts a small HTTP server ([`server`]: std sockets
//! and `poll(2)`, no async runtime; request heads parsed by `httparse`; [`http`] says why the
//! server is ours) on threads of the lowest priority, with limits on connections and their time
//! ([`conns`]) so that one client cannot starve the others. It serves one self-contained page
//! (`page.html`, embedded in the binary), `/status` (JSON, [`status`]) and `/snapshot.jpg`
//! ([`snapshot`]). It is read-only: nothing it serves moves a servo or fires the laser.
//!
//! Cost to the loop ([`publish`]): after each frame the loop leaves the frame's record in a slot
//! behind a `try_lock` (a fixed-size copy, no allocation; a busy slot skips the frame). It copies the
//! frame's pixels only when a viewer has asked for a snapshot since the last copy, and at most once
//! per [`snapshot::MIN_FRAME_INTERVAL`] whatever the number of viewers: the compressed bytes of an
//! MJPEG camera frame as they arrived, else the decoded pixels, which the server thread scales down
//! and encodes. The loop never waits
//! for a viewer: a viewer that is slow only gets older frames.
//!
//! # Troubleshooting
//! * `live.listen ...: Address already in use`: another program (or another `balltrack run`) holds
//!   the port; pick another in `[live] listen`.
//! * The page does not load from the laptop: the board's USB gadget address is 192.168.7.2 (the
//!   laptop is 192.168.7.1); `listen = "127.0.0.1:8080"` only serves the board itself; use
//!   `"0.0.0.0:8080"` to serve every interface.
//! * `503 too many viewers`: `[live] max_viewers` pages are already open (a closed page frees its
//!   place after [`server::VIEWER_IDLE`]).
//! * `503 busy: try again`: every thread answering that kind of request (snapshots, or the page and
//!   status) was busy and as many requests queued (a script hammering the board); `408`: the
//!   request head did not come within [`server::HEAD_TIMEOUT`].
//!   Both are counted in `/status` (`view.shed`, `view.timed_out`).

pub mod answer;
pub mod conns;
pub mod http;
pub mod publish;
pub mod route;
pub mod server;
pub mod snapshot;
pub mod status;

#[cfg(test)]
mod tests;

pub use publish::{Published, Publisher};
pub use server::{ViewError, ViewServer};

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
