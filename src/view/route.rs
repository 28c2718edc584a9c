//! What a request asks for, decided without any I/O, and the table of open pages that enforces
//! `max_viewers`.

use gimbal::clock::Timestamp;
use std::time::Duration;

/// A page that has not asked for anything for this long is taken as closed.
pub const VIEWER_IDLE: Duration = Duration::from_secs(3);
/// Longer request targets are refused (414).
pub const MAX_URL_BYTES: usize = 512;

/// What a request asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Route {
    /// `/`: the page.
    Page,
    /// `/status`: the JSON; from the page when it names its viewer id.
    Status(Option<u64>),
    /// `/snapshot.jpg`: the last frame.
    Snapshot(Option<u64>),
    /// A bad request: the 4xx status to answer with, and why.
    Bad(u16, &'static str),
}

/// Decides a request from its method and target.
pub fn route(method: &str, url: &str) -> Route {
    if url.len() > MAX_URL_BYTES {
        return Route::Bad(414, "request target too long");
    }
    if method != "GET" && method != "HEAD" {
        return Route::Bad(405, "read-only: only GET and HEAD");
    }
    let (path, query) = url.split_once('?').unwrap_or((url, ""));
    let viewer = match viewer_of(query) {
        Ok(v) => v,
        Err(why) => return Route::Bad(400, why),
    };
    match path {
        "/" | "/index.html" => Route::Page,
        "/status" => Route::Status(viewer),
        "/snapshot.jpg" => Route::Snapshot(viewer),
        _ => Route::Bad(404, "no such page"),
    }
}

/// The `viewer=HEX` parameter of a query (other parameters are ignored, such as the page's
/// cache-busting `n=`).
fn viewer_of(query: &str) -> Result<Option<u64>, &'static str> {
    let mut found = None;
    for pair in query.split('&').filter(|p| !p.is_empty()) {
        let (k, v) = pair.split_once('=').unwrap_or((pair, ""));
        if k == "viewer" {
            if v.is_empty() || v.len() > 16 {
                return Err("viewer must be 1 to 16 hex digits");
            }
            found = Some(u64::from_str_radix(v, 16).map_err(|_| "viewer must be hex digits")?);
        }
    }
    Ok(found)
}

/// The pages open now, at most `max` of them.
#[derive(Debug, Clone)]
pub struct Viewers {
    max: usize,
    seen: Vec<(u64, Timestamp)>,
}

impl Viewers {
    /// An empty table for at most `max` pages.
    pub fn new(max: usize) -> Viewers {
        Viewers {
            max,
            seen: Vec::with_capacity(max),
        }
    }

    /// The page `id` asks at `now`: true when it may (it is open already or there is room).
    pub fn admit(&mut self, id: u64, now: Timestamp) -> bool {
        self.seen.retain(|(_, t)| now - *t < VIEWER_IDLE);
        if let Some(v) = self.seen.iter_mut().find(|(i, _)| *i == id) {
            v.1 = now;
            return true;
        }
        if self.seen.len() >= self.max {
            return false;
        }
        self.seen.push((id, now));
        true
    }

    /// Pages open at `now`.
    pub fn open(&self, now: Timestamp) -> usize {
        self.seen
            .iter()
            .filter(|(_, t)| now - *t < VIEWER_IDLE)
            .count()
    }

    /// The most allowed.
    pub fn max(&self) -> usize {
        self.max
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bad_requests_get_the_right_4xx() {
        assert_eq!(route("GET", "/"), Route::Page);
        assert_eq!(route("HEAD", "/status"), Route::Status(None));
        assert_eq!(
            route("GET", "/status?viewer=ab12&n=3"),
            Route::Status(Some(0xab12))
        );
        assert_eq!(route("GET", "/snapshot.jpg?n=9"), Route::Snapshot(None));
        assert!(matches!(route("POST", "/status"), Route::Bad(405, _)));
        assert!(matches!(route("PUT", "/servo"), Route::Bad(405, _)));
        assert!(matches!(route("GET", "/servo?pan=10"), Route::Bad(404, _)));
        assert!(matches!(route("GET", "/../etc/passwd"), Route::Bad(404, _)));
        assert!(matches!(
            route("GET", "/status?viewer=xyz"),
            Route::Bad(400, _)
        ));
        assert!(matches!(
            route("GET", "/status?viewer="),
            Route::Bad(400, _)
        ));
        assert!(matches!(
            route("GET", "/status?viewer=11112222333344445"),
            Route::Bad(400, _)
        ));
        let long = format!("/{}", "a".repeat(MAX_URL_BYTES));
        assert!(matches!(route("GET", &long), Route::Bad(414, _)));
    }

    #[test]
    fn at_most_max_pages_are_open_and_a_closed_one_frees_its_place() {
        let t = |ms: u64| Timestamp::from_micros(ms * 1000);
        let mut v = Viewers::new(2);
        assert!(v.admit(1, t(0)) && v.admit(2, t(10)));
        assert!(!v.admit(3, t(20)), "a third page is refused");
        assert!(v.admit(1, t(2000)), "an open page keeps its place");
        assert_eq!(v.open(t(2000)), 2);
        // Page 2 stops asking; after VIEWER_IDLE its place is free.
        let later = t(10) + VIEWER_IDLE;
        assert!(v.admit(3, later));
        assert!(!v.admit(2, later), "page 2 came back to a full table");
    }
}
