//! The colour-table compiler: a low-priority thread that compiles the tables the tracker wants
//! (the confirming model's, and the light-corrected variants) while the loop runs on without them.
//! The loop forwards what the detector wanted ([`crate::vision::detect::Detector::take_wanted_corrections`])
//! over a channel; the vision code itself keeps no threads and no shared state.

use crate::vision::detect::Classifier;
use crate::vision::lut::ColourSpace;
use crate::vision::white::{Correction, Corrections};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{self, Receiver, RecvTimeoutError, Sender};
use std::sync::Arc;
use std::time::Duration;

/// How often the thread, while it waits for a request, looks whether the run is stopping.
pub const STOP_POLL: Duration = Duration::from_millis(100);

/// The loop's end of the channel: each wanted correction is sent once.
pub struct TableRequests {
    tx: Sender<Correction>,
    asked: Corrections,
}

impl TableRequests {
    /// A channel: the loop's end and the thread's.
    pub fn channel() -> (TableRequests, Receiver<Correction>) {
        let (tx, rx) = mpsc::channel();
        let requests = TableRequests {
            tx,
            asked: Corrections::EMPTY,
        };
        (requests, rx)
    }

    /// Sends the corrections in `wanted` not sent before (nothing, and no allocation, when there are
    /// none). A thread that has ended (no light correction, or stopped) is not an error.
    pub fn forward(&mut self, wanted: Corrections) {
        let new = wanted.without(self.asked);
        if new.is_empty() {
            return;
        }
        for c in new {
            let _ = self.tx.send(c);
        }
        self.asked = self.asked.union(new);
    }
}

/// What there is to compile.
pub struct TableWork {
    /// The confirming model, compiled once.
    pub confirm: Option<Arc<Classifier>>,
    /// The classifier whose light-corrected variants the tracker wants, and where its wants arrive.
    pub corrections: Option<(Classifier, Receiver<Correction>)>,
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
    pub fn spawn(self, stop: Arc<AtomicBool>) -> std::io::Result<()> {
        if self.is_empty() {
            return Ok(());
        }
        std::thread::Builder::new()
            .name("colour-tables".into())
            .spawn(move || {
                crate::os::lower_this_thread("colour tables");
                self.run(&stop)
            })
            .map(drop)
    }

    fn run(self, stop: &AtomicBool) {
        if let Some(k) = &self.confirm {
            k.table(self.space);
        }
        let Some((c, wants)) = self.corrections else {
            return;
        };
        while !stop.load(Ordering::Relaxed) {
            match wants.recv_timeout(STOP_POLL) {
                Ok(want) => c.corrected(want).prepare(self.space),
                Err(RecvTimeoutError::Timeout) => {}
                Err(RecvTimeoutError::Disconnected) => return,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wanted_correction_is_sent_once_however_often_it_is_wanted() {
        let (mut requests, rx) = TableRequests::channel();
        let warm = Correction { warm: 2, gain: 0 };
        let dim = Correction { warm: 0, gain: 1 };
        let mut wanted = Corrections::EMPTY;
        wanted.insert(warm);
        requests.forward(wanted);
        requests.forward(wanted);
        wanted.insert(dim);
        requests.forward(wanted);
        requests.forward(Corrections::EMPTY);
        let sent: Vec<Correction> = rx.try_iter().collect();
        assert_eq!(sent, vec![warm, dim]);
    }

    #[test]
    fn the_thread_compiles_what_is_sent_and_ends_when_the_loop_is_gone() {
        let mut classifier = Classifier::bundled();
        let compiler = classifier.defer_corrections();
        let (mut requests, rx) = TableRequests::channel();
        let space = ColourSpace::YCbCrFull;
        let warm = Correction { warm: 1, gain: 0 };
        assert!(!compiler.corrected(warm).is_ready(space));
        let work = TableWork {
            confirm: None,
            corrections: Some((compiler.clone(), rx)),
            space,
        };
        let stop = Arc::new(AtomicBool::new(false));
        let mut wanted = Corrections::EMPTY;
        wanted.insert(warm);
        requests.forward(wanted);
        drop(requests);
        // With the sender gone, the thread compiles what was sent and returns: run it here.
        work.run(&stop);
        assert!(compiler.corrected(warm).is_ready(space));
    }
}
