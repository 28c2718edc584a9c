//! The `[cue]` section: what the formation tells the tracker before it sees the ball.

use crate::geometry::cue::{Formation, PoseSigma};
use serde::{Deserialize, Serialize};

/// The `[cue]` section of `run`'s config. Off by default.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CueConfig {
    /// Use the cue (off by default).
    pub enabled: bool,
    /// Where the ball flies relative to the observer's heading when the formation holds its
    /// station: `formation = { bearing_deg = 0.0, elevation_deg = 5.0, range_m = 15.0,
    /// sigma_deg = 8.0 }`. Through the attitude from `[mavlink]` when there is one, else
    /// relative to the body's level axes.
    pub formation: Option<FormationConfig>,
    /// The ball-carrying aircraft's MAVLink system id: its GLOBAL_POSITION_INT on the `[mavlink]`
    /// link (forwarded by a telemetry mesh or the ground station) is the cue while fresh, the
    /// formation's geometry standing in otherwise. 0: none.
    pub system_id: u8,
    /// One standard deviation of one aircraft's GPS position, m, per axis (GLOBAL_POSITION_INT
    /// carries no accuracy of its own); the relative position's is √2 times this.
    pub gps_sigma_m: f64,
    /// Where the ball hangs relative to the target aircraft's GPS antenna, north, east, down, m
    /// (a ball on a line 3 m below it: `[0.0, 0.0, 3.0]`).
    pub ball_offset_m: [f64; 3],
    /// One standard deviation of the observer's attitude estimate, degrees.
    pub attitude_sigma_deg: f64,
    /// One standard deviation of the gimbal's angles (backlash, calibration), degrees.
    pub gimbal_sigma_deg: f64,
    /// A fix older than this is no cue, ms.
    pub max_age_ms: u64,
    /// A candidate more than this many standard deviations from a fresh cue's centre is reported
    /// only when the verifier is very sure of it (`outside_p_ball`): the cue weighs, it does not
    /// blind.
    pub gate_sigmas: f64,
    /// The `p_ball` a candidate outside the cue's ellipse needs to be reported.
    pub outside_p_ball: f64,
    /// LOST for this long with a fresh cue, the gimbal turns to the cue's bearing, s.
    pub slew_after_s: f64,
}

impl Default for CueConfig {
    fn default() -> Self {
        CueConfig {
            enabled: false,
            formation: None,
            system_id: 0,
            gps_sigma_m: 3.0,
            ball_offset_m: [0.0; 3],
            attitude_sigma_deg: 2.0,
            gimbal_sigma_deg: 1.0,
            max_age_ms: 1000,
            gate_sigmas: 4.0,
            outside_p_ball: 0.9,
            slew_after_s: 0.5,
        }
    }
}

/// The formation's geometry in the configuration (see [`Formation`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FormationConfig {
    /// Bearing from the observer's heading, degrees, positive to the right.
    pub bearing_deg: f64,
    /// Elevation above the horizon, degrees, positive up.
    #[serde(default)]
    pub elevation_deg: f64,
    /// Range, metres.
    pub range_m: f64,
    /// One standard deviation of the direction, degrees.
    pub sigma_deg: f64,
}

impl FormationConfig {
    /// As the geometry takes it.
    pub fn formation(&self) -> Formation {
        Formation {
            bearing_deg: self.bearing_deg,
            elevation_deg: self.elevation_deg,
            range_m: self.range_m,
            sigma_deg: self.sigma_deg,
        }
    }
}

impl CueConfig {
    /// The pose's share of the cue's error.
    pub fn pose_sigma(&self) -> PoseSigma {
        PoseSigma {
            attitude_deg: self.attitude_sigma_deg,
            gimbal_deg: self.gimbal_sigma_deg,
        }
    }

    /// Checks the section (only when enabled); the message starts with the key.
    ///
    /// # Errors
    /// The first setting out of range, named.
    pub fn validate(&self) -> Result<(), String> {
        if !self.enabled {
            return Ok(());
        }
        let finite_ge0 = |v: f64| v.is_finite() && v >= 0.0;
        if !finite_ge0(self.attitude_sigma_deg) || !finite_ge0(self.gimbal_sigma_deg) {
            return Err("cue.attitude_sigma_deg and cue.gimbal_sigma_deg must be >= 0".into());
        }
        if !(self.gate_sigmas.is_finite() && self.gate_sigmas > 0.0) {
            return Err(format!(
                "cue.gate_sigmas = {}: must be > 0",
                self.gate_sigmas
            ));
        }
        if !(0.0..=1.0).contains(&self.outside_p_ball) {
            return Err(format!(
                "cue.outside_p_ball = {}: must be in 0..1",
                self.outside_p_ball
            ));
        }
        if !finite_ge0(self.slew_after_s) {
            return Err(format!(
                "cue.slew_after_s = {}: must be >= 0",
                self.slew_after_s
            ));
        }
        if self.max_age_ms == 0 {
            return Err("cue.max_age_ms must be > 0".into());
        }
        if !(finite_ge0(self.gps_sigma_m) && self.ball_offset_m.iter().all(|v| v.is_finite())) {
            return Err("cue.gps_sigma_m must be >= 0 and cue.ball_offset_m numbers".into());
        }
        let Some(f) = &self.formation else {
            if self.system_id != 0 {
                return Ok(());
            }
            return Err(
                "cue.formation: not set, and no cue.system_id either: the cue has no source".into(),
            );
        };
        let ok = f.bearing_deg.is_finite()
            && (-90.0..=90.0).contains(&f.elevation_deg)
            && f.range_m.is_finite()
            && f.range_m > 0.0
            && f.sigma_deg.is_finite()
            && f.sigma_deg > 0.0
            && f.sigma_deg < 90.0;
        if !ok {
            return Err(format!(
                "cue.formation = {f:?}: bearing a number, elevation -90..90, range > 0, sigma 0..90 degrees"
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn off_by_default_and_a_bad_section_is_refused_with_its_key() {
        let c: CueConfig = toml::from_str("").unwrap();
        assert!(!c.enabled && c.validate().is_ok());
        let no_source: CueConfig = toml::from_str("enabled = true").unwrap();
        assert!(no_source
            .validate()
            .unwrap_err()
            .starts_with("cue.formation"));
        let linked: CueConfig = toml::from_str("enabled = true\nsystem_id = 2").unwrap();
        assert!(linked.validate().is_ok(), "the link is a source");
        let good =
            "enabled = true\nformation = { bearing_deg = 0.0, range_m = 15.0, sigma_deg = 8.0 }\n";
        let c: CueConfig = toml::from_str(good).unwrap();
        assert!(c.validate().is_ok(), "{:?}", c.validate());
        for (bad, key) in [
            ("gate_sigmas = -1.0", "cue.gate_sigmas"),
            ("outside_p_ball = 1.5", "cue.outside_p_ball"),
            ("slew_after_s = nan", "cue.slew_after_s"),
            ("attitude_sigma_deg = -2.0", "cue.attitude_sigma_deg"),
        ] {
            let c: CueConfig = toml::from_str(&format!("{good}{bad}\n")).unwrap();
            let e = c.validate().unwrap_err();
            assert!(e.starts_with(key), "{bad}: {e}");
        }
        let far = good.replace("range_m = 15.0", "range_m = -3.0");
        let c: CueConfig = toml::from_str(&far).unwrap();
        assert!(c.validate().unwrap_err().starts_with("cue.formation"));
        assert!(toml::from_str::<CueConfig>("enabled = true\nbearing = 3").is_err());
    }
}
