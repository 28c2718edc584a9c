//! Parking the servos: at the end of a run, and from the watchdog through handles of its own (parking
//! must not wait for a stuck loop).

use super::watchdog::{Stage, WatchdogActions};
use crate::record::health::Health;
use gimbal::pwm::PwmChannel;
use gimbal::servo::Servo;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use std::time::Duration;

/// Parks both servos; true when both writes worked.
pub fn park_both<P: PwmChannel>(pan: &mut Servo<P>, tilt: &mut Servo<P>) -> bool {
    // Both, even when the first fails.
    let pan_ok = pan.park().is_ok();
    let tilt_ok = tilt.park().is_ok();
    pan_ok & tilt_ok
}

/// A PWM output and the pulse that parks its servo.
#[derive(Debug)]
pub struct ParkOutput<P> {
    /// The output (a second handle on the servo's channel).
    pub pwm: P,
    /// The park pulse, ns.
    pub park_ns: u64,
}

/// What the watchdog does: parks through its own handles and tells the loop.
pub struct ParkServos<P> {
    /// The outputs.
    pub outputs: Vec<ParkOutput<P>>,
    /// `watchdog_parked` is set here.
    pub health: Arc<Health>,
}

impl<P: PwmChannel + Send> WatchdogActions for ParkServos<P> {
    fn tripped(&mut self, stage: Stage, silent: Duration) {
        let mut ok = true;
        for o in &mut self.outputs {
            ok &= o.pwm.resync().is_ok() && o.pwm.set_duty_ns(o.park_ns).is_ok();
        }
        self.health.watchdog_parked.store(true, Ordering::Relaxed);
        eprintln!(
            "balltrack: watchdog: no progress for {} ms in stage {}; servos parked{}",
            silent.as_millis(),
            stage.name(),
            if ok { "" } else { " (a PWM write failed)" }
        );
    }

    fn recovered(&mut self, stage: Stage) {
        eprintln!(
            "balltrack: watchdog: the loop is running again ({})",
            stage.name()
        );
    }
}
