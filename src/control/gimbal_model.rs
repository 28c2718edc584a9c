//! Where the gimbal pointed at a given moment: hobby servos report nothing back, so the controller
//! keeps the commands it issued with their times and runs them through the servos' first-order lag.
//! A frame's direction measurement needs the gimbal's angles at that frame's exposure, which lies
//! between commands (the camera's latency is longer than a frame).

use std::collections::VecDeque;

/// Commands remembered (more than the camera's latency in frames).
const HISTORY_LEN: usize = 16;

/// One command and where the gimbal was when it was issued.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    /// When the command reached the servos, s.
    t_s: f64,
    /// The command, degrees (pan, tilt).
    cmd_deg: [f64; 2],
    /// The gimbal's angles at `t_s`, degrees.
    start_deg: [f64; 2],
}

/// The commands issued and the servo lag they went through.
#[derive(Debug, Clone, PartialEq)]
pub struct GimbalModel {
    tau_s: f64,
    segments: VecDeque<Segment>,
}

impl GimbalModel {
    /// A gimbal at rest at `deg` from time `t_s`, with servos of time constant `tau_s`.
    pub fn at_rest(deg: [f64; 2], t_s: f64, tau_s: f64) -> GimbalModel {
        let mut segments = VecDeque::with_capacity(HISTORY_LEN + 1);
        segments.push_back(Segment {
            t_s,
            cmd_deg: deg,
            start_deg: deg,
        });
        GimbalModel { tau_s, segments }
    }

    fn follow(&self, s: &Segment, t_s: f64) -> [f64; 2] {
        let dt = (t_s - s.t_s).max(0.0);
        let k = if self.tau_s > 0.0 {
            (-dt / self.tau_s).exp()
        } else {
            0.0
        };
        [0, 1].map(|i| s.cmd_deg[i] + (s.start_deg[i] - s.cmd_deg[i]) * k)
    }

    /// The gimbal's angles at `t_s` (before the oldest command remembered: where that one started).
    pub fn angles_at(&self, t_s: f64) -> [f64; 2] {
        let i = self.segments.partition_point(|s| s.t_s <= t_s);
        match i.checked_sub(1).and_then(|i| self.segments.get(i)) {
            Some(s) => self.follow(s, t_s),
            None => self.segments.front().map_or([0.0; 2], |s| s.start_deg),
        }
    }

    /// The angles at `t_s` if a command `cmd_deg` were to reach the servos at `cmd_t_s` (after the
    /// last one), without issuing it.
    pub fn angles_with(&self, cmd_t_s: f64, cmd_deg: [f64; 2], t_s: f64) -> [f64; 2] {
        let last = self.segments.back().map_or(cmd_t_s, |s| s.t_s);
        let cmd_t_s = cmd_t_s.max(last);
        if t_s < cmd_t_s || !cmd_deg.iter().all(|v| v.is_finite()) {
            return self.angles_at(t_s);
        }
        let seg = Segment {
            t_s: cmd_t_s,
            cmd_deg,
            start_deg: self.angles_at(cmd_t_s),
        };
        self.follow(&seg, t_s)
    }

    /// A command that reaches the servos at `t_s` (not before the last one: a command issued out
    /// of order replaces it from the last one's time). Non-finite values are ignored.
    pub fn command(&mut self, t_s: f64, cmd_deg: [f64; 2]) {
        if !(t_s.is_finite() && cmd_deg.iter().all(|v| v.is_finite())) {
            return;
        }
        let last = self.segments.back().map_or(t_s, |s| s.t_s);
        let t_s = t_s.max(last);
        let start_deg = self.angles_at(t_s);
        self.segments.push_back(Segment {
            t_s,
            cmd_deg,
            start_deg,
        });
        while self.segments.len() > HISTORY_LEN {
            self.segments.pop_front();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_follows_the_first_order_lag_and_the_past_is_remembered() {
        let mut g = GimbalModel::at_rest([0.0, 0.0], 0.0, 0.04);
        g.command(0.1, [10.0, -5.0]);
        assert_eq!(g.angles_at(0.05), [0.0, 0.0]);
        let a = g.angles_at(0.14);
        assert!(
            (a[0] - 10.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-9,
            "{a:?}"
        );
        assert!((a[1] + 5.0 * (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{a:?}");
        g.command(0.2, [0.0, 0.0]);
        let at_02 = 10.0 * (1.0 - (-2.5f64).exp());
        assert!((g.angles_at(0.2)[0] - at_02).abs() < 1e-9);
        assert!((g.angles_at(0.24)[0] - at_02 * (-1.0f64).exp()).abs() < 1e-9);
        // Earlier times still give the first command's response.
        assert!((g.angles_at(0.14)[0] - a[0]).abs() < 1e-12);
        let with = g.angles_with(0.3, [5.0, 0.0], 0.34);
        g.command(0.3, [5.0, 0.0]);
        assert_eq!(with, g.angles_at(0.34));
        g.command(0.4, [f64::NAN, 1.0]);
        assert!(g.angles_at(1.0).iter().all(|v| v.is_finite()));
    }
}
