//! The colour-table compiler: a low-priority thread that compiles the tables the tracker asked for
//! (the confirming model's, and the light-corrected variants) while the loop runs on without them.

use super::sleep_for;
use crate::vision::detect::Classifier;
use crate::vision::lut::ColourSpace;
use gimbal::clock::Clock;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// The tracker's requests for corrected tables are looked at this often.
pub const REQUEST_POLL: Duration = Duration::from_millis(100);
/// The thread's nice value: the lowest priority, so that on the board's single core it never takes
/// frames from the tracker.
const LOWEST_PRIORITY: libc::c_int = 19;

/// What there is to compile.
pub struct TableWork {
    /// The confirming model, compiled once.
    pub confirm: Option<Arc<Classifier>>,
    /// The classifier whose light-corrected variants the tracker asks for.
    pub corrections: Option<Classifier>,
    /// The colour space frames arrive in.
    pub space: ColourSpace,
}

impl TableWork {
    /// Whether there is anything to do.
    pub fn is_empty(&self) -> bool {
        self.confirm.is_none() && self.corrections.is_none()
    }

    /// Starts the thread (nothing when there is nothing to compile); it ends when `stop` is set.
    ///
    /// # Errors
    /// The OS refused a thread.
    pub fn spawn<C: Clock + 'static>(self, clock: C, stop: Arc<AtomicBool>) -> std::io::Result<()> {
        if self.is_empty() {
            return Ok(());
        }
        std::thread::Builder::new()
            .name("colour-tables".into())
            .spawn(move || {
                // SAFETY: setpriority has no memory effects; on Linux `who` 0 is the calling thread.
                unsafe { libc::setpriority(libc::PRIO_PROCESS, 0, LOWEST_PRIORITY) };
                self.run(&clock, &stop)
            })
            .map(drop)
    }

    fn run<C: Clock>(self, clock: &C, stop: &AtomicBool) {
        if let Some(k) = &self.confirm {
            k.table(self.space);
        }
        let Some(c) = self.corrections else { return };
        while !stop.load(Ordering::Relaxed) {
            for want in c.take_requests() {
                c.corrected(want).prepare(self.space);
            }
            sleep_for(clock, REQUEST_POLL, stop);
        }
    }
}
