//! What the process asks of the operating system for its own threads. (Devices are the `gimbal`
//! crate's; this is only the scheduler.)

/// The nice value of a background thread: the lowest priority, so that on the board's single core
/// it never takes frames from the tracker.
pub const LOWEST_PRIORITY: libc::c_int = 19;

/// Lowers the calling thread to [`LOWEST_PRIORITY`] (on Linux a priority is a thread's, and the
/// threads it starts inherit it). When the OS refuses, says so on stderr, naming `what`.
pub fn lower_this_thread(what: &str) {
    #[cfg(target_os = "linux")]
    {
        // SAFETY: setpriority has no memory preconditions; on Linux `who` 0 is the calling thread.
        if unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, LOWEST_PRIORITY) } != 0 {
            eprintln!(
                "balltrack: {what}: could not lower its priority: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    #[cfg(not(target_os = "linux"))]
    let _ = what;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[cfg(target_os = "linux")]
    #[test]
    fn a_lowered_thread_runs_at_the_lowest_priority_and_its_caller_does_not() {
        // SAFETY: getpriority has no memory preconditions; `who` 0 is the calling thread.
        let nice = || unsafe { libc::getpriority(libc::PRIO_PROCESS, 0) };
        let before = nice();
        let lowered = std::thread::spawn(move || {
            lower_this_thread("test");
            nice()
        })
        .join()
        .unwrap();
        assert_eq!(lowered, LOWEST_PRIORITY);
        assert_eq!(nice(), before, "the calling thread kept its priority");
    }
}
