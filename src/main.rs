//! The `balltrack` command line.
use std::process::ExitCode;

mod cli;

/// Counts live and peak heap bytes, so `bench` can report the pipeline's memory on any target
/// (including under qemu, where the host's resident size says nothing about the guest).
pub struct CountingAlloc;

static LIVE: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
static PEAK: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);

// SAFETY: forwards to the system allocator unchanged; only adds atomic counters.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        let p = unsafe { std::alloc::System.alloc(l) };
        if !p.is_null() {
            let now = LIVE.fetch_add(l.size(), std::sync::atomic::Ordering::Relaxed) + l.size();
            PEAK.fetch_max(now, std::sync::atomic::Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(p, l) };
        LIVE.fetch_sub(l.size(), std::sync::atomic::Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

/// The largest number of heap bytes live at once so far.
pub fn peak_heap_bytes() -> usize {
    PEAK.load(std::sync::atomic::Ordering::Relaxed)
}

fn main() -> ExitCode {
    // A closed pipe (`balltrack ... | head`) ends the program quietly, as it does for other tools,
    // instead of a panic in println!.
    // A file grown past the size limit (RLIMIT_FSIZE, or a filesystem's maximum) must fail the write
    // with EFBIG, which the logs handle like a full disk, instead of killing the process.
    // SAFETY: setting the dispositions of two signals before any thread starts.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    match cli::run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("balltrack: error: {}", error_chain(&e));
            ExitCode::from(2)
        }
    }
}

/// The error and its causes, joined by ": ", leaving out a cause the message before it already
/// shows (errors that print their source in their own message, as `"...: {source}"` does).
fn error_chain(e: &anyhow::Error) -> String {
    let mut out = String::new();
    let mut previous = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !previous.is_empty() && previous.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
        previous = text;
    }
    out
}
