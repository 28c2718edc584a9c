//! The little HTTP the view speaks, without I/O of its own: a request's head parsed from the bytes
//! read so far (with [`httparse`]), and an answer laid out as bytes. One request per connection
//! (every answer says `Connection: close`), GET and HEAD only, no request bodies: that is all the
//! page and `curl` need.
//!
//! Why the server around it is ours ([`super::conns`], [`super::server`]: std sockets and
//! `poll(2)`) rather than an HTTP server crate: the first view ran on `tiny_http`, which has no cap
//! on open connections and no timeout on a request head, so one client opening 100 connections and
//! sending nothing held every worker thread and the page got no answer (the must-show of issue 22
//! failed on it). Parsing, where a crate does it better than hand-written code, is `httparse`'s.

/// The longest request head read (request line and headers); longer ones get 431.
pub const MAX_HEAD_BYTES: usize = 8 * 1024;
/// The most headers a request may have; more get 431 (a browser sends about a dozen).
pub const MAX_HEADERS: usize = 48;

/// What a complete request head says.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Head {
    /// `GET`, `HEAD`, ... as sent.
    pub method: String,
    /// The request target (`/status?viewer=ab`).
    pub target: String,
}

/// Looks at the bytes a client sent so far: `Ok(None)` while the head is incomplete, the head when
/// it is complete, or the 4xx status and why when it cannot be a request.
pub fn parse_head(buf: &[u8]) -> Result<Option<Head>, (u16, &'static str)> {
    let mut headers = [httparse::EMPTY_HEADER; MAX_HEADERS];
    let mut req = httparse::Request::new(&mut headers);
    match req.parse(buf) {
        Ok(httparse::Status::Partial) if buf.len() > MAX_HEAD_BYTES => {
            Err((431, "request head too large"))
        }
        Ok(httparse::Status::Partial) => Ok(None),
        Ok(httparse::Status::Complete(len)) if len > MAX_HEAD_BYTES => {
            Err((431, "request head too large"))
        }
        Ok(httparse::Status::Complete(_)) => match (req.method, req.path) {
            (Some(method), Some(target)) => Ok(Some(Head {
                method: method.to_string(),
                target: target.to_string(),
            })),
            // A complete parse always has both; kept as a 400 rather than a panic.
            _ => Err((400, "not an HTTP/1.x request line")),
        },
        Err(httparse::Error::TooManyHeaders) => Err((431, "too many request headers")),
        Err(httparse::Error::Version) => Err((400, "not an HTTP/1.x request line")),
        Err(httparse::Error::HeaderName | httparse::Error::HeaderValue) => {
            Err((400, "a malformed request header"))
        }
        Err(_) => Err((400, "not an HTTP/1.x request line")),
    }
}

/// An answer to send.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Answer {
    /// The status code.
    pub code: u16,
    /// Its `Content-Type`.
    pub content_type: &'static str,
    /// More headers (names and values this module's callers make: never from a client).
    pub headers: Vec<(&'static str, String)>,
    /// The body.
    pub body: Vec<u8>,
}

impl Answer {
    /// A plain-text answer `"{code}: {why}"`.
    pub fn text(code: u16, why: &str) -> Answer {
        Answer {
            code,
            content_type: "text/plain; charset=utf-8",
            headers: Vec::new(),
            body: format!("{code}: {why}\n").into_bytes(),
        }
    }

    /// The answer's bytes: status line, headers (its length, `Connection: close`), then the body
    /// unless `head_only` (a HEAD request).
    pub fn to_bytes(&self, head_only: bool) -> Vec<u8> {
        let mut out = format!(
            "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nConnection: close\r\n",
            self.code,
            reason(self.code),
            self.content_type,
            self.body.len()
        );
        for (k, v) in &self.headers {
            // A value with a line break would start a header of its own: left out (never made here).
            if !v.contains(['\r', '\n']) {
                out.push_str(&format!("{k}: {v}\r\n"));
            }
        }
        out.push_str("\r\n");
        let mut bytes = out.into_bytes();
        if !head_only {
            bytes.extend_from_slice(&self.body);
        }
        bytes
    }
}

fn reason(code: u16) -> &'static str {
    match code {
        200 => "OK",
        400 => "Bad Request",
        404 => "Not Found",
        405 => "Method Not Allowed",
        408 => "Request Timeout",
        414 => "URI Too Long",
        431 => "Request Header Fields Too Large",
        503 => "Service Unavailable",
        _ => "",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_head_is_read_when_complete_and_garbage_is_a_400() {
        assert_eq!(parse_head(b"GET /status HTTP/1.1\r\nHost: x\r\n"), Ok(None));
        assert_eq!(
            parse_head(b"GET /status?viewer=1 HTTP/1.1\r\nHost: x\r\n\r\n"),
            Ok(Some(Head {
                method: "GET".into(),
                target: "/status?viewer=1".into()
            }))
        );
        assert_eq!(parse_head(b"hello\r\n\r\n").unwrap_err().0, 400);
        assert_eq!(parse_head(b"GET / SMTP\r\n\r\n").unwrap_err().0, 400);
        assert_eq!(parse_head(b"\xff\xfe\r\n\r\n").unwrap_err().0, 400);
        assert_eq!(
            parse_head(b"GET / HTTP/1.1\r\nno colon\r\n\r\n")
                .unwrap_err()
                .0,
            400
        );
        assert_eq!(parse_head(b"GET / HTTP/2.0\r\n\r\n").unwrap_err().0, 400);
        let big = vec![b'a'; MAX_HEAD_BYTES + 1];
        assert_eq!(parse_head(&big).unwrap_err().0, 431);
        // A complete head that is too long, and one with too many headers.
        let long = format!(
            "GET / HTTP/1.1\r\nX-Pad: {}\r\n\r\n",
            "p".repeat(MAX_HEAD_BYTES)
        );
        assert_eq!(parse_head(long.as_bytes()).unwrap_err().0, 431);
        let many = format!(
            "GET / HTTP/1.1\r\n{}\r\n",
            "X-A: 1\r\n".repeat(MAX_HEADERS + 1)
        );
        assert_eq!(parse_head(many.as_bytes()).unwrap_err().0, 431);
    }

    #[test]
    fn an_answer_carries_its_length_and_a_head_request_gets_no_body() {
        let mut a = Answer::text(503, "busy");
        a.headers.push(("X-A", "1".into()));
        a.headers.push(("X-B", "bad\r\nX-C: 2".into()));
        let full = String::from_utf8(a.to_bytes(false)).unwrap();
        assert!(
            full.starts_with("HTTP/1.1 503 Service Unavailable\r\n"),
            "{full}"
        );
        assert!(full.contains("Content-Length: 10\r\n") && full.contains("X-A: 1\r\n"));
        assert!(
            !full.contains("X-C"),
            "a header value with a line break is left out"
        );
        assert!(full.ends_with("\r\n\r\n503: busy\n"));
        let head = String::from_utf8(a.to_bytes(true)).unwrap();
        assert!(head.ends_with("\r\n\r\n") && head.contains("Content-Length: 10"));
    }
}
