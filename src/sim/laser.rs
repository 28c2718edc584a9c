//! The UT390B in the virtual flight: a port (`Read + Write`, as the serial line is) that speaks the
//! device's protocol on the run's clock. A shot answers with what the beam meets when it completes:
//! the ball's true distance (with the ranging noise) on a hit, the occluder's or the scenery's on a
//! miss, out of range when nothing is near enough, and now and then a weak-signal failure. The real
//! driver and the flight loop's laser thread read it unchanged.

use super::rng::SimRng;
use super::scenario::LaserSpec;
use super::world::BeamHit;
use gimbal::clock::{Clock, Timestamp};
use gimbal::rangefinder::protocol::{distance_packet, rapid_packet, Command};
use std::collections::VecDeque;
use std::io::{Read, Write};
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A distance the device sent, with the truth at that moment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SentReading {
    /// When, on the run's clock.
    pub t: Timestamp,
    /// What it said, mm.
    pub distance_mm: u32,
    /// The beam was on the ball.
    pub on_ball: bool,
    /// The ball's true distance then, mm.
    pub ball_mm: f64,
}

/// What the world and the device share: the beam now, and the device's record of its replies.
#[derive(Debug, Default)]
pub struct LaserScene {
    /// Where the beam goes now (set by the virtual camera as time moves).
    pub beam: Option<BeamHit>,
    /// Every distance sent.
    pub sent: Vec<SentReading>,
    /// Shots that failed (out of range, weak signal).
    pub failed: u64,
}

/// The device end of the virtual serial line.
pub struct VirtualUt390b<C: Clock> {
    clock: C,
    spec: LaserSpec,
    scene: Arc<Mutex<LaserScene>>,
    rng: SimRng,
    command: Vec<u8>,
    out: VecDeque<u8>,
    shot_due: Option<Timestamp>,
    rapid: Option<(Timestamp, u16)>,
}

impl<C: Clock> VirtualUt390b<C> {
    /// A device on `clock` answering from `scene`; `seed` seeds its noise and failures.
    pub fn new(clock: C, spec: &LaserSpec, scene: Arc<Mutex<LaserScene>>, seed: u64) -> Self {
        VirtualUt390b {
            clock,
            spec: spec.clone(),
            scene,
            rng: SimRng::new(seed, 3),
            command: Vec::new(),
            out: VecDeque::new(),
            shot_due: None,
            rapid: None,
        }
    }

    fn on_command(&mut self, now: Timestamp) {
        let secs = Duration::from_secs_f64;
        if self.command == Command::SingleShot.bytes() {
            self.shot_due = Some(now + secs(self.spec.single_s));
        } else if self.command == Command::RapidStart.bytes() {
            self.rapid = Some((now + secs(self.spec.rapid_s), 2));
        } else if self.command == Command::RapidStop.bytes() {
            self.rapid = None;
        }
        // Every command is acknowledged (a type-60 packet).
        self.out.extend(b"*00026062#");
    }

    /// Emits what has come due by `now`.
    fn answer(&mut self, now: Timestamp) {
        if self.shot_due.is_some_and(|t| now >= t) {
            self.shot_due = None;
            self.shot(now, None);
        }
        if let Some((due, index)) = self.rapid {
            if now >= due {
                let next = due + Duration::from_secs_f64(self.spec.rapid_s);
                self.rapid = Some((next, if index >= 99 { 2 } else { index + 1 }));
                self.shot(now, Some(index));
            }
        }
    }

    /// One measurement of what the beam meets now.
    fn shot(&mut self, now: Timestamp, index: Option<u16>) {
        let weak = self.rng.uniform() < self.spec.weak_rate;
        let noise = self.rng.normal() * self.spec.sigma_mm;
        let Ok(mut scene) = self.scene.lock() else {
            return;
        };
        let beam = scene.beam;
        let range = beam.and_then(|b| b.range_m).filter(|_| !weak);
        let Some((hit, range_m)) = beam.zip(range) else {
            scene.failed += 1;
            let text: &[u8] = if weak {
                b"MEDIUM2 AND THIN NOT MATCH\r\n"
            } else {
                b"OUT_RAN dist = 30\r\n"
            };
            self.out.extend(text);
            return;
        };
        let mm = (range_m * 1000.0 + noise).round().max(0.0) as u32;
        scene.sent.push(SentReading {
            t: now,
            distance_mm: mm,
            on_ball: hit.on_ball,
            ball_mm: hit.ball_range_m * 1000.0,
        });
        let packet = match index {
            Some(i) => rapid_packet(i, mm),
            None => distance_packet(mm),
        };
        self.out.extend(packet);
    }
}

impl<C: Clock> Read for VirtualUt390b<C> {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        self.answer(self.clock.now());
        let n = buf.len().min(self.out.len());
        for (b, v) in buf.iter_mut().zip(self.out.drain(..n)) {
            *b = v;
        }
        Ok(n)
    }
}

impl<C: Clock> Write for VirtualUt390b<C> {
    fn write(&mut self, bytes: &[u8]) -> std::io::Result<usize> {
        let now = self.clock.now();
        for &b in bytes {
            if b == b'*' {
                self.command.clear();
            }
            self.command.push(b);
            if b == b'#' {
                self.on_command(now);
                self.command.clear();
            }
        }
        Ok(bytes.len())
    }

    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use gimbal::clock::ManualClock;
    use gimbal::rangefinder::{LaserConfig, Reading, Ut390b};

    #[test]
    fn the_driver_reads_the_ball_on_a_hit_and_the_backdrop_on_a_miss_at_the_devices_pace() {
        let (clock, time) = ManualClock::new();
        let scene = Arc::new(Mutex::new(LaserScene::default()));
        let spec = LaserSpec {
            weak_rate: 0.0,
            sigma_mm: 0.0,
            ..LaserSpec::default()
        };
        let port = VirtualUt390b::new(clock.clone(), &spec, scene.clone(), 1);
        let mut dev = Ut390b::new(port, LaserConfig::default());
        let beam = |on_ball, range| BeamHit {
            on_ball,
            range_m: Some(range),
            error_deg: 0.0,
            ball_deg: 1.0,
            ball_range_m: 12.0,
        };
        scene.lock().unwrap().beam = Some(beam(true, 12.0));
        dev.send(Command::RapidStart).unwrap();
        let mut got = Vec::new();
        for k in 0..100 {
            if k == 50 {
                scene.lock().unwrap().beam = Some(beam(false, 45.0));
            }
            time.advance(Duration::from_millis(10));
            got.extend(dev.poll(clock.now()).unwrap());
        }
        let mm: Vec<u32> = got
            .iter()
            .filter_map(|r| match r {
                Reading::Distance { distance_mm, .. } => Some(*distance_mm),
                _ => None,
            })
            .collect();
        // One second of rapid fire: a reading every 0.33 s, the first on the ball, the two after the
        // beam moved off it (at 0.5 s) on the backdrop.
        assert_eq!(mm, vec![12_000, 45_000, 45_000], "{got:?}");
        let sent = &scene.lock().unwrap().sent;
        assert!(sent[0].on_ball && !sent[1].on_ball && !sent[2].on_ball);
    }
}
