//! The autopilot as the flight loop sees it: one trait, whose calls never wait. The real one is the
//! MAVLink device ([`gimbal::mavlink::Mavlink`], a thread of its own on the serial port or UDP); the
//! fake ([`FakeAutopilot`]) is scripted by a test through its [`FakeHandle`].

use gimbal::mavlink::attitude::AttitudeSample;
use gimbal::mavlink::dialect::MavMessage;
use gimbal::mavlink::position::PositionSample;
use gimbal::mavlink::{LinkEvent, LinkStatus, Mavlink, News};
use std::sync::{Arc, Mutex};

/// What the loop asks of the autopilot link, once per frame. Neither call may wait on the link.
pub trait Autopilot: Send {
    /// When there is news without waiting for it: the status into `status`, and the ATTITUDE and
    /// LOCAL_POSITION_NED samples and the events since the last call onto `news`; true then. False
    /// leaves both as they were (the next call gets what this one missed).
    fn poll(&mut self, status: &mut LinkStatus, news: &mut News) -> bool;

    /// Queues `message` to be sent; false when it could not be queued now.
    fn send(&mut self, message: MavMessage) -> bool;
}

impl Autopilot for Mavlink {
    fn poll(&mut self, status: &mut LinkStatus, news: &mut News) -> bool {
        self.try_poll(status, news)
    }

    fn send(&mut self, message: MavMessage) -> bool {
        self.try_send(message)
    }
}

#[derive(Default)]
struct FakeState {
    status: LinkStatus,
    news: News,
    sent: Vec<MavMessage>,
    busy: bool,
}

/// A scripted autopilot: what its [`FakeHandle`] sets is what the loop polls.
#[derive(Clone, Default)]
pub struct FakeAutopilot(Arc<Mutex<FakeState>>);

/// The test's side of a [`FakeAutopilot`].
#[derive(Clone)]
pub struct FakeHandle(Arc<Mutex<FakeState>>);

impl FakeAutopilot {
    /// A fake that has seen nothing, and its handle.
    pub fn new() -> (FakeAutopilot, FakeHandle) {
        let f = FakeAutopilot::default();
        let h = FakeHandle(f.0.clone());
        (f, h)
    }
}

fn lock(m: &Mutex<FakeState>) -> std::sync::MutexGuard<'_, FakeState> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl FakeHandle {
    /// Sets the status the loop will see.
    pub fn set_status(&self, s: LinkStatus) {
        lock(&self.0).status = s;
    }

    /// Queues an ATTITUDE sample.
    pub fn push_attitude(&self, a: AttitudeSample) {
        lock(&self.0).news.attitude.push(a);
    }

    /// Queues a LOCAL_POSITION_NED sample.
    pub fn push_position(&self, p: PositionSample) {
        lock(&self.0).news.position.push(p);
    }

    /// Queues an event.
    pub fn push_event(&self, e: LinkEvent) {
        lock(&self.0).news.events.push(e);
    }

    /// While busy, polls and sends fail, as when the device's thread holds its slot.
    pub fn set_busy(&self, busy: bool) {
        lock(&self.0).busy = busy;
    }

    /// What the loop sent, taken.
    pub fn take_sent(&self) -> Vec<MavMessage> {
        std::mem::take(&mut lock(&self.0).sent)
    }
}

impl Autopilot for FakeAutopilot {
    fn poll(&mut self, status: &mut LinkStatus, news: &mut News) -> bool {
        let mut s = lock(&self.0);
        if s.busy {
            return false;
        }
        status.clone_from(&s.status);
        news.attitude.append(&mut s.news.attitude);
        news.position.append(&mut s.news.position);
        news.events.append(&mut s.news.events);
        true
    }

    fn send(&mut self, message: MavMessage) -> bool {
        let mut s = lock(&self.0);
        if s.busy {
            return false;
        }
        s.sent.push(message);
        true
    }
}
