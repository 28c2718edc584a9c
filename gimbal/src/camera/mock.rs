//! A scripted camera, for tests (feature `testing`).

use super::{Camera, CameraError, CameraOpener, FrameMeta, Mode};
use std::time::Duration;

/// One scripted step of a [`MockCamera`].
#[derive(Debug, Clone)]
pub enum MockStep {
    /// Deliver this payload with this sequence number and time.
    Frame {
        /// Sequence number.
        sequence: u32,
        /// Time, µs.
        t_us: u64,
        /// Payload.
        payload: Vec<u8>,
    },
    /// Time out.
    Timeout,
    /// Vanish (ENODEV).
    Gone,
}

/// A scripted camera.
pub struct MockCamera {
    mode: Mode,
    steps: std::collections::VecDeque<MockStep>,
}

impl Camera for MockCamera {
    fn mode(&self) -> Mode {
        self.mode
    }

    fn next_frame(
        &mut self,
        timeout: Duration,
        out: &mut Vec<u8>,
    ) -> Result<FrameMeta, CameraError> {
        match self.steps.pop_front() {
            Some(MockStep::Frame {
                sequence,
                t_us,
                payload,
            }) => {
                out.clear();
                out.extend_from_slice(&payload);
                Ok(FrameMeta {
                    sequence,
                    t_us,
                    len: payload.len(),
                })
            }
            Some(MockStep::Timeout) | None => Err(CameraError::Timeout(timeout)),
            Some(MockStep::Gone) => Err(CameraError::Gone("ENODEV (scripted)".into())),
        }
    }
}

/// Opens [`MockCamera`]s from a script: each open takes the next entry (`None` = the device is not
/// there), with the mode the "driver" sets.
pub struct MockOpener {
    /// Per open: `Some((mode the driver sets, steps))`, or `None` for "no such device".
    pub opens: std::collections::VecDeque<Option<(Option<Mode>, Vec<MockStep>)>>,
}

impl CameraOpener for MockOpener {
    fn open(&mut self, mode: &Mode) -> Result<Box<dyn Camera>, CameraError> {
        match self.opens.pop_front().flatten() {
            Some((set, steps)) => Ok(Box::new(MockCamera {
                mode: set.unwrap_or(*mode),
                steps: steps.into(),
            })),
            None => Err(CameraError::Gone("no such device (scripted)".into())),
        }
    }
}
