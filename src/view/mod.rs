//! The web view: what the tracker sees, in a browser on the field (`[view]` in `run`'s config).
//! The camera as a frame source is [`crate::capture`].
//!
//! `[view] enabled = true` in `run`'s config starts a small HTTP server ([`server`]: std sockets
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
//! * `view.listen ...: Address already in use`: another program (or another `balltrack run`) holds
//!   the port; pick another in `[view] listen`.
//! * The page does not load from the laptop: the board's USB gadget address is 192.168.7.2 (the
//!   laptop is 192.168.7.1); `listen = "127.0.0.1:8080"` only serves the board itself; use
//!   `"0.0.0.0:8080"` to serve every interface.
//! * `503 too many viewers`: `[view] max_viewers` pages are already open (a closed page frees its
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

pub use crate::record::sink::Published;
pub use publish::Publisher;
pub use server::{ViewError, ViewServer};

pub use crate::config::view::{ViewConfig, ViewConfigError, MAX_VIEWERS_LIMIT};
