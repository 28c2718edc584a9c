//! Hardware PWM outputs.
//!
//! [`SysfsPwm`] drives one channel of a Linux PWM chip through sysfs (`/sys/class/pwm`), as on the
//! BeagleBone Black's EHRPWM modules. It finds the chip by its device address (chip numbers change between
//! boots and images), exports the channel and waits until udev has made its files writable, accepts both
//! channel directory names (`pwm0` on mainline kernels, `pwm-4:0` on BeagleBoard 4.14/4.19 kernels),
//! writes the period before the duty cycle (duty first when the period shrinks) so the duty never
//! exceeds the period, and reads back what it wrote.
//!
//! # Troubleshooting
//! * **No chip at the address** (`PwmError::ChipNotFound`): the pin is not muxed to PWM. Run
//!   `config-pin P9_14 pwm` and `config-pin P9_21 pwm` (cape-universal images), or load a PWM overlay in
//!   `/boot/uEnv.txt` (e.g. `uboot_overlay_addr4=/lib/firmware/BB-EHRPWM1-P9_14-P9_16.dtbo`), then reboot.
//! * **Permission denied** (`PwmError::Io` with `PermissionDenied`): the files belong to root until udev
//!   fixes them. Add the user to the group the image's udev rule uses (`sudo adduser $USER gpio` on
//!   4.19/5.10 images, `pwm` on 4.14) and log in again, or install `firmware/udev/81-balltrack-pwm.rules`.
//! * **EINVAL writing `period`**: the other channel of the same EHRPWM module runs at another period;
//!   both channels of one module must share it.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Errors from a PWM output, each naming the file and what to do.
#[derive(Debug, thiserror::Error)]
pub enum PwmError {
    /// No PWM chip under the sysfs root belongs to the device address.
    #[error("no PWM chip for device {address} under {root}: {hint}")]
    ChipNotFound {
        /// The device address looked for (e.g. `48302200`).
        address: String,
        /// Where it was looked for.
        root: PathBuf,
        /// What to do: on `/sys`, set the pin to PWM; under another root, what that tree lacks.
        hint: &'static str,
    },
    /// The chip has no such channel.
    #[error("PWM chip {chip} has {npwm} channels, no channel {channel}")]
    NoChannel {
        /// The chip directory.
        chip: PathBuf,
        /// Channels it has.
        npwm: u32,
        /// Channel asked for.
        channel: u32,
    },
    /// The channel directory did not appear, or stayed unwritable, after export.
    #[error("PWM channel {channel} of {chip} was exported but {waited:?} later its files are still not writable (udev rule missing? see the gimbal::pwm docs)")]
    ExportTimeout {
        /// The chip directory.
        chip: PathBuf,
        /// The channel.
        channel: u32,
        /// How long it waited.
        waited: Duration,
    },
    /// A file could not be read or written.
    #[error("{op} {path}: {source}{hint}")]
    Io {
        /// What was being done (`writing 20000000 to`, `reading`...).
        op: String,
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
        /// What to do about it.
        hint: &'static str,
    },
    /// A value read back differs from the one written.
    #[error("wrote {wrote} to {path} but read back {read}")]
    Readback {
        /// The file.
        path: PathBuf,
        /// Value written.
        wrote: u64,
        /// Value read.
        read: String,
    },
    /// A duty cycle longer than the period was asked for.
    #[error("duty cycle {duty_ns} ns exceeds the period {period_ns} ns")]
    DutyExceedsPeriod {
        /// Requested duty.
        duty_ns: u64,
        /// Current period.
        period_ns: u64,
    },
}

/// The writes that take an output from (`period`, `duty`) to (`new_period`, `new_duty`) without the
/// duty ever exceeding the period: duty first when the period shrinks below it, unchanged values not
/// rewritten. Shared by every backend so they cannot disagree.
pub fn ordered_writes(
    period: u64,
    duty: u64,
    new_period: u64,
    new_duty: u64,
) -> Result<Vec<(&'static str, u64)>, PwmError> {
    if new_duty > new_period {
        return Err(PwmError::DutyExceedsPeriod {
            duty_ns: new_duty,
            period_ns: new_period,
        });
    }
    let mut w = Vec::with_capacity(3);
    let mut duty = duty;
    if new_period < duty {
        w.push(("duty_cycle", new_duty));
        duty = new_duty;
    }
    if new_period != period {
        w.push(("period", new_period));
    }
    if new_duty != duty {
        w.push(("duty_cycle", new_duty));
    }
    Ok(w)
}

/// One PWM output.
pub trait PwmChannel {
    /// Sets period and duty cycle (ns) together, in an order that never makes the duty exceed the period.
    ///
    /// # Errors
    /// [`PwmError`] from the backend.
    fn configure(&mut self, period_ns: u64, duty_ns: u64) -> Result<(), PwmError>;
    /// Sets the duty cycle (ns) at the current period.
    ///
    /// # Errors
    /// [`PwmError::DutyExceedsPeriod`], or the backend's error.
    fn set_duty_ns(&mut self, duty_ns: u64) -> Result<(), PwmError>;
    /// Starts or stops the output.
    ///
    /// # Errors
    /// The backend's error.
    fn set_enabled(&mut self, on: bool) -> Result<(), PwmError>;
    /// The period last set, ns.
    fn period_ns(&self) -> u64;
    /// The duty cycle last set, ns.
    fn duty_ns(&self) -> u64;
    /// Reads the output's state back from the hardware, for a second handle on a channel that another
    /// one drives (the watchdog's), whose remembered values may be stale. Nothing to do by default.
    ///
    /// # Errors
    /// [`PwmError`] from the backend.
    fn resync(&mut self) -> Result<(), PwmError> {
        Ok(())
    }
}

fn io_err(op: impl Into<String>, path: &Path, source: std::io::Error) -> PwmError {
    let hint = match source.kind() {
        std::io::ErrorKind::PermissionDenied => {
            " (permission denied: add the user to the gpio group, or install firmware/udev/81-balltrack-pwm.rules)"
        }
        std::io::ErrorKind::NotFound => " (file missing: is the PWM overlay loaded and the channel exported?)",
        _ => "",
    };
    PwmError::Io {
        op: op.into(),
        path: path.to_path_buf(),
        source,
        hint,
    }
}

fn write_value(path: &Path, v: impl std::fmt::Display) -> Result<(), PwmError> {
    let text = v.to_string();
    let mut f = fs::OpenOptions::new()
        .write(true)
        .open(path)
        .map_err(|e| io_err(format!("opening for writing {text} to"), path, e))?;
    f.write_all(text.as_bytes())
        .map_err(|e| io_err(format!("writing {text} to"), path, e))
}

/// `v` in decimal, in `buf`: what `to_string` gives, without allocating.
fn decimal(mut v: u64, buf: &mut [u8; 20]) -> &[u8] {
    let mut i = buf.len();
    loop {
        i -= 1;
        buf[i] = b'0' + (v % 10) as u8;
        v /= 10;
        if v == 0 {
            return &buf[i..];
        }
    }
}

fn read_value(path: &Path) -> Result<String, PwmError> {
    fs::read_to_string(path)
        .map(|s| s.trim().to_string())
        .map_err(|e| io_err("reading", path, e))
}

/// Finds the PWM chip of a device: the `pwmchipN` under `root/class/pwm` whose real path contains the
/// device address (e.g. `48302200` for EHRPWM1 on the BeagleBone Black).
///
/// # Errors
/// [`PwmError::ChipNotFound`].
pub fn find_chip(root: &Path, address: &str) -> Result<PathBuf, PwmError> {
    let class = root.join("class/pwm");
    let mut found: Vec<PathBuf> = Vec::new();
    if let Ok(rd) = fs::read_dir(&class) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if !name.starts_with("pwmchip") {
                continue;
            }
            let real = fs::canonicalize(e.path()).unwrap_or_else(|_| e.path());
            if real.to_string_lossy().contains(&format!("/{address}.")) {
                found.push(real);
            }
        }
    }
    found.sort();
    found
        .into_iter()
        .next()
        .ok_or_else(|| PwmError::ChipNotFound {
            address: address.into(),
            root: root.into(),
            hint: chip_hint(root, on_a_beaglebone()),
        })
}

/// Whether this machine is a BeagleBone (its device tree says so): a missing chip under `/sys` is
/// then a pin to mux; anywhere else there is no such pin to mux.
fn on_a_beaglebone() -> bool {
    fs::read_to_string("/proc/device-tree/model").is_ok_and(|m| m.contains("BeagleBone"))
}

/// What to do about a missing chip: on the board's `/sys` the pin is not muxed; on another
/// machine's `/sys` there is no servo PWM at all; under any other root (a fake tree or a test rig)
/// the tree is missing or lacks that chip.
fn chip_hint(root: &Path, board: bool) -> &'static str {
    if root == Path::new("/sys") && !board {
        "this machine is not a BeagleBone, so its /sys has no servo PWM (on a desktop, make a fake tree with `balltrack gimbal --pwm-root DIR --make-fake-tree center` and set pwm.root = \"DIR\")"
    } else if root == Path::new("/sys") {
        "the pin is not set to PWM (run `config-pin P9_14 pwm` / `config-pin P9_21 pwm`, or load the EHRPWM overlay in /boot/uEnv.txt)"
    } else if !root.join("class/pwm").is_dir() {
        "that directory is not a sysfs tree (it has no class/pwm; `balltrack gimbal --pwm-root DIR --make-fake-tree` makes a fake one, the board's is /sys)"
    } else {
        "this tree has no chip at that address (a fake tree from --make-fake-tree has 48302200 and 48300200)"
    }
}

/// One channel of a sysfs PWM chip.
#[derive(Debug)]
pub struct SysfsPwm {
    dir: PathBuf,
    period_ns: u64,
    duty_ns: u64,
    enabled: bool,
    /// `dir/duty_cycle`, joined once: a servo's write each frame then allocates nothing.
    duty_path: PathBuf,
}

impl SysfsPwm {
    /// Opens `channel` of the chip at device `address` under `root` (`/sys` on the board), exporting it
    /// if needed and waiting up to `export_timeout` for udev to make its files writable.
    ///
    /// # Errors
    /// [`PwmError`] naming the path and the fix.
    pub fn open(
        root: &Path,
        address: &str,
        channel: u32,
        export_timeout: Duration,
    ) -> Result<Self, PwmError> {
        let chip = find_chip(root, address)?;
        let npwm: u32 = read_value(&chip.join("npwm"))?.parse().unwrap_or(0);
        if channel >= npwm {
            return Err(PwmError::NoChannel {
                chip,
                npwm,
                channel,
            });
        }
        let dir = match channel_dir(&chip, channel) {
            Some(d) => d,
            None => {
                write_value(&chip.join("export"), channel)?;
                let t0 = Instant::now();
                loop {
                    if let Some(d) = channel_dir(&chip, channel) {
                        if fs::OpenOptions::new()
                            .write(true)
                            .open(d.join("period"))
                            .is_ok()
                        {
                            break d;
                        }
                    }
                    if t0.elapsed() >= export_timeout {
                        return Err(PwmError::ExportTimeout {
                            chip,
                            channel,
                            waited: export_timeout,
                        });
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
            }
        };
        let period_ns = read_value(&dir.join("period"))?.parse().unwrap_or(0);
        let duty_ns = read_value(&dir.join("duty_cycle"))?.parse().unwrap_or(0);
        let enabled = read_value(&dir.join("enable"))
            .map(|v| v == "1")
            .unwrap_or(false);
        Ok(SysfsPwm {
            duty_path: dir.join("duty_cycle"),
            dir,
            period_ns,
            duty_ns,
            enabled,
        })
    }

    /// The channel's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Reads period, duty cycle and enable back from sysfs: for a second handle on a channel that
    /// another one drives (the watchdog's), whose remembered values may be stale.
    ///
    /// # Errors
    /// [`PwmError`] naming the file.
    pub fn resync(&mut self) -> Result<(), PwmError> {
        self.period_ns = read_value(&self.dir.join("period"))?.parse().unwrap_or(0);
        self.duty_ns = read_value(&self.dir.join("duty_cycle"))?
            .parse()
            .unwrap_or(0);
        self.enabled = read_value(&self.dir.join("enable"))
            .map(|v| v == "1")
            .unwrap_or(false);
        Ok(())
    }

    /// Writes `duty_cycle` with the number formatted on the stack, so that a servo's write each
    /// frame allocates nothing; read back only when the write fails, to say what the file holds
    /// (`configure` reads back every value it writes). The file is opened by its path each time
    /// rather than kept open: a node that goes away (an overlay unloaded, or a fake tree's file
    /// replaced) is then an error at the next write, at the cost of one path lookup.
    fn write_duty(&self, v: u64) -> Result<(), PwmError> {
        use std::io::Write;
        let p = &self.duty_path;
        let mut buf = [0u8; 20];
        let text = decimal(v, &mut buf);
        // O_TRUNC: sysfs takes a write as the whole value and ignores it; a plain file (the fake
        // tree) would otherwise keep the tail of a longer number written before.
        let written = fs::OpenOptions::new()
            .write(true)
            .truncate(true)
            .open(p)
            .and_then(|mut f| f.write_all(text));
        if let Err(e) = written {
            let held = read_value(p).unwrap_or_else(|r| r.to_string());
            return Err(io_err(format!("writing {v} to (it holds {held:?})"), p, e));
        }
        Ok(())
    }

    fn write_checked(&self, file: &str, v: u64) -> Result<(), PwmError> {
        let p = self.dir.join(file);
        write_value(&p, v)?;
        let back = read_value(&p)?;
        if back.parse::<u64>().ok() != Some(v) {
            return Err(PwmError::Readback {
                path: p,
                wrote: v,
                read: back,
            });
        }
        Ok(())
    }
}

/// The channel directory, under either naming: `pwmN` (mainline) or `pwm-C:N` (BeagleBoard 4.11+).
fn channel_dir(chip: &Path, channel: u32) -> Option<PathBuf> {
    let plain = chip.join(format!("pwm{channel}"));
    if plain.is_dir() {
        return Some(plain);
    }
    let suffix = format!(":{channel}");
    fs::read_dir(chip)
        .ok()?
        .flatten()
        .map(|e| e.path())
        .find(|p| {
            p.is_dir()
                && p.file_name()
                    .and_then(|n| n.to_str())
                    .is_some_and(|n| n.starts_with("pwm-") && n.ends_with(&suffix))
        })
}

impl PwmChannel for SysfsPwm {
    fn resync(&mut self) -> Result<(), PwmError> {
        SysfsPwm::resync(self)
    }

    fn configure(&mut self, period_ns: u64, duty_ns: u64) -> Result<(), PwmError> {
        for (file, v) in ordered_writes(self.period_ns, self.duty_ns, period_ns, duty_ns)? {
            self.write_checked(file, v)?;
            if file == "period" {
                self.period_ns = v;
            } else {
                self.duty_ns = v;
            }
        }
        Ok(())
    }

    fn set_duty_ns(&mut self, duty_ns: u64) -> Result<(), PwmError> {
        if duty_ns > self.period_ns {
            return Err(PwmError::DutyExceedsPeriod {
                duty_ns,
                period_ns: self.period_ns,
            });
        }
        if duty_ns != self.duty_ns {
            self.write_duty(duty_ns)?;
            self.duty_ns = duty_ns;
        }
        Ok(())
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), PwmError> {
        if on != self.enabled {
            self.write_checked("enable", on as u64)?;
            self.enabled = on;
        }
        Ok(())
    }

    fn period_ns(&self) -> u64 {
        self.period_ns
    }

    fn duty_ns(&self) -> u64 {
        self.duty_ns
    }
}

/// A PWM output that records every write, for tests of the code that drives servos.
#[cfg(any(test, feature = "testing"))]
#[derive(Debug, Default, Clone)]
pub struct MockPwm {
    /// Every write, in order: (`"period"`/`"duty_cycle"`/`"enable"`, value).
    pub writes: Vec<(&'static str, u64)>,
    period: u64,
    duty: u64,
    /// Whether the output is on.
    pub enabled: bool,
    /// When set, every write fails (to test how callers handle a PWM that stops working).
    pub fail: bool,
}

#[cfg(any(test, feature = "testing"))]
impl MockPwm {
    fn check(&self) -> Result<(), PwmError> {
        if self.fail {
            return Err(io_err(
                "writing to",
                Path::new("mock"),
                std::io::Error::other("injected failure"),
            ));
        }
        Ok(())
    }
}

#[cfg(any(test, feature = "testing"))]
impl PwmChannel for MockPwm {
    fn configure(&mut self, period_ns: u64, duty_ns: u64) -> Result<(), PwmError> {
        self.check()?;
        for (file, v) in ordered_writes(self.period, self.duty, period_ns, duty_ns)? {
            self.writes.push((file, v));
            if file == "period" {
                self.period = v;
            } else {
                self.duty = v;
            }
        }
        Ok(())
    }

    fn set_duty_ns(&mut self, duty_ns: u64) -> Result<(), PwmError> {
        self.check()?;
        if duty_ns > self.period {
            return Err(PwmError::DutyExceedsPeriod {
                duty_ns,
                period_ns: self.period,
            });
        }
        if duty_ns != self.duty {
            self.writes.push(("duty_cycle", duty_ns));
            self.duty = duty_ns;
        }
        Ok(())
    }

    fn set_enabled(&mut self, on: bool) -> Result<(), PwmError> {
        self.check()?;
        if on != self.enabled {
            self.writes.push(("enable", on as u64));
            self.enabled = on;
        }
        Ok(())
    }

    fn period_ns(&self) -> u64 {
        self.period
    }

    fn duty_ns(&self) -> u64 {
        self.duty
    }
}

/// A fake sysfs PWM tree in a directory, laid out as a BeagleBone kernel lays it out: for tests, for
/// `balltrack` runs on a desktop, and for CI.
pub mod fake {
    use std::fs;
    use std::path::{Path, PathBuf};

    /// How the kernel names channel directories.
    #[derive(Debug, Clone, Copy, PartialEq, Eq)]
    pub enum Naming {
        /// `pwm0`, `pwm1` (mainline).
        Plain,
        /// `pwm-3:0`, `pwm-3:1` (BeagleBoard 4.11+ kernels).
        Beagle,
    }

    /// Creates `root/devices/platform/ocp/<module>.epwmss/<address>.pwm/pwm/pwmchip<chip>` with two
    /// channels and the `root/class/pwm/pwmchip<chip>` link to it. With `exported`, the channel
    /// directories exist (as after `export`) with `period`, `duty_cycle`, `enable` and `polarity`.
    /// Returns the chip directory.
    ///
    /// # Errors
    /// The OS error.
    pub fn add_chip(
        root: &Path,
        module: &str,
        address: &str,
        chip: u32,
        naming: Naming,
        exported: bool,
    ) -> std::io::Result<PathBuf> {
        let dev = root.join(format!(
            "devices/platform/ocp/{module}.epwmss/{address}.pwm/pwm/pwmchip{chip}"
        ));
        fs::create_dir_all(&dev)?;
        fs::write(dev.join("npwm"), "2\n")?;
        fs::write(dev.join("export"), "")?;
        fs::write(dev.join("unexport"), "")?;
        let class = root.join("class/pwm");
        fs::create_dir_all(&class)?;
        let link = class.join(format!("pwmchip{chip}"));
        if !link.exists() {
            std::os::unix::fs::symlink(&dev, &link)?;
        }
        if exported {
            for ch in 0..2 {
                export_channel(&dev, chip, ch, naming)?;
            }
        }
        Ok(dev)
    }

    /// Creates a channel's directory and files, as the kernel does on export.
    ///
    /// # Errors
    /// The OS error.
    pub fn export_channel(
        chip_dir: &Path,
        chip: u32,
        channel: u32,
        naming: Naming,
    ) -> std::io::Result<PathBuf> {
        let d = match naming {
            Naming::Plain => chip_dir.join(format!("pwm{channel}")),
            Naming::Beagle => chip_dir.join(format!("pwm-{chip}:{channel}")),
        };
        fs::create_dir_all(&d)?;
        for (f, v) in [
            ("period", "0\n"),
            ("duty_cycle", "0\n"),
            ("enable", "0\n"),
            ("polarity", "normal\n"),
        ] {
            fs::write(d.join(f), v)?;
        }
        Ok(d)
    }

    /// The two BeagleBone Black gimbal chips of the 2015 wiring, already exported: EHRPWM1 (P9_14, pan,
    /// channel 0) at 48302200 as chip 4 and EHRPWM0 (P9_21, tilt, channel 1) at 48300200 as chip 1.
    ///
    /// # Errors
    /// The OS error.
    pub fn beaglebone(root: &Path, naming: Naming) -> std::io::Result<()> {
        add_chip(root, "48302000", "48302200", 4, naming, true)?;
        add_chip(root, "48300000", "48300200", 1, naming, true)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::fake::{self, Naming};
    use super::*;

    fn read(p: &Path) -> String {
        fs::read_to_string(p).unwrap().trim().to_string()
    }

    #[test]
    fn writes_period_then_duty_in_nanoseconds_under_both_namings() {
        for naming in [Naming::Plain, Naming::Beagle] {
            let t = tempfile::tempdir().unwrap();
            fake::beaglebone(t.path(), naming).unwrap();
            let mut p =
                SysfsPwm::open(t.path(), "48302200", 0, Duration::from_millis(100)).unwrap();
            let expect_dir = if naming == Naming::Plain {
                "pwm0"
            } else {
                "pwm-4:0"
            };
            assert!(p.dir().ends_with(expect_dir), "{:?}", p.dir());
            assert!(p.dir().to_string_lossy().contains("48302200.pwm"));
            p.configure(20_000_000, 1_500_000).unwrap();
            p.set_enabled(true).unwrap();
            assert_eq!(read(&p.dir().join("period")), "20000000");
            assert_eq!(read(&p.dir().join("duty_cycle")), "1500000");
            assert_eq!(read(&p.dir().join("enable")), "1");
            // The tilt servo is channel 1 of the other module.
            let q = SysfsPwm::open(t.path(), "48300200", 1, Duration::from_millis(100)).unwrap();
            assert!(q.dir().to_string_lossy().contains("48300200.pwm"));
        }
    }

    #[test]
    fn write_order_never_lets_duty_exceed_period() {
        let mut m = MockPwm::default();
        m.configure(20_000_000, 1_500_000).unwrap();
        assert_eq!(
            m.writes,
            vec![("period", 20_000_000), ("duty_cycle", 1_500_000)]
        );
        m.writes.clear();
        // Shrinking the period below the current duty: duty first.
        m.configure(1_000_000, 500_000).unwrap();
        assert_eq!(
            m.writes,
            vec![("duty_cycle", 500_000), ("period", 1_000_000)]
        );
        assert!(matches!(
            m.set_duty_ns(2_000_000),
            Err(PwmError::DutyExceedsPeriod { .. })
        ));
        assert!(matches!(
            m.configure(10, 20),
            Err(PwmError::DutyExceedsPeriod { .. })
        ));
        // Unchanged values are not rewritten.
        m.writes.clear();
        m.set_duty_ns(500_000).unwrap();
        assert!(m.writes.is_empty());
    }

    #[test]
    fn the_chip_is_found_by_address_not_number() {
        let t = tempfile::tempdir().unwrap();
        // Numbers as another image would assign them.
        fake::add_chip(t.path(), "48302000", "48302200", 0, Naming::Plain, true).unwrap();
        fake::add_chip(t.path(), "48300000", "48300200", 3, Naming::Plain, true).unwrap();
        assert!(find_chip(t.path(), "48302200")
            .unwrap()
            .ends_with("48302200.pwm/pwm/pwmchip0"));
        assert!(find_chip(t.path(), "48300200")
            .unwrap()
            .ends_with("pwmchip3"));
    }

    #[test]
    fn a_missing_chip_says_how_to_enable_it() {
        let t = tempfile::tempdir().unwrap();
        let e = SysfsPwm::open(t.path(), "48302200", 0, Duration::from_millis(10)).unwrap_err();
        assert!(matches!(e, PwmError::ChipNotFound { .. }));
        // A root other than /sys is a fake tree or a rig: config-pin would not help there.
        assert!(!e.to_string().contains("config-pin"), "{e}");
        assert!(e.to_string().contains("no class/pwm"), "{e}");
        assert!(chip_hint(Path::new("/sys"), true).contains("config-pin P9_14 pwm"));
        // Off the board, /sys has no such pin to mux: the desktop's way is a fake tree.
        let desk = chip_hint(Path::new("/sys"), false);
        assert!(
            !desk.contains("config-pin") && desk.contains("--make-fake-tree"),
            "{desk}"
        );
        std::fs::create_dir_all(t.path().join("class/pwm")).unwrap();
        let e = SysfsPwm::open(t.path(), "48302200", 0, Duration::from_millis(10)).unwrap_err();
        assert!(e.to_string().contains("no chip at that address"), "{e}");
        fake::add_chip(t.path(), "48302000", "48302200", 4, Naming::Plain, true).unwrap();
        let e = SysfsPwm::open(t.path(), "48302200", 5, Duration::from_millis(10)).unwrap_err();
        assert!(matches!(e, PwmError::NoChannel { npwm: 2, .. }), "{e}");
    }

    #[test]
    fn export_waits_for_the_channel_to_appear() {
        let t = tempfile::tempdir().unwrap();
        let chip =
            fake::add_chip(t.path(), "48302000", "48302200", 4, Naming::Beagle, false).unwrap();
        // Plays the kernel and udev: when "0" is written to export, the channel appears a little later.
        let c = chip.clone();
        let kernel = std::thread::spawn(move || {
            for _ in 0..200 {
                if fs::read_to_string(c.join("export"))
                    .unwrap_or_default()
                    .trim()
                    == "0"
                {
                    std::thread::sleep(Duration::from_millis(30));
                    fake::export_channel(&c, 4, 0, Naming::Beagle).unwrap();
                    return true;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
            false
        });
        let p = SysfsPwm::open(t.path(), "48302200", 0, Duration::from_secs(2)).unwrap();
        assert!(kernel.join().unwrap());
        assert!(p.dir().ends_with("pwm-4:0"));
        // Nobody answers the export: a timeout naming the chip.
        let t2 = tempfile::tempdir().unwrap();
        fake::add_chip(t2.path(), "48302000", "48302200", 4, Naming::Plain, false).unwrap();
        let e = SysfsPwm::open(t2.path(), "48302200", 0, Duration::from_millis(50)).unwrap_err();
        assert!(matches!(e, PwmError::ExportTimeout { .. }), "{e}");
    }

    #[test]
    fn permission_denied_names_the_file_and_the_group() {
        use std::os::unix::fs::PermissionsExt;
        let t = tempfile::tempdir().unwrap();
        fake::beaglebone(t.path(), Naming::Plain).unwrap();
        let mut p = SysfsPwm::open(t.path(), "48302200", 0, Duration::from_millis(10)).unwrap();
        let period = p.dir().join("period");
        fs::set_permissions(&period, fs::Permissions::from_mode(0o444)).unwrap();
        // Root ignores file modes; only check the message when the write really fails.
        if let Err(e) = p.configure(20_000_000, 1_500_000) {
            let s = e.to_string();
            assert!(s.contains("period") && s.contains("gpio group"), "{s}");
        } else {
            // Running as root: simulate with a directory in place of the file instead.
            fs::remove_file(&period).unwrap();
            fs::create_dir(&period).unwrap();
            let mut p = SysfsPwm {
                dir: p.dir().to_path_buf(),
                period_ns: 0,
                duty_ns: 0,
                enabled: false,
                duty_path: PathBuf::new(),
            };
            let e = p.configure(20_000_000, 1_500_000).unwrap_err();
            assert!(e.to_string().contains("period"), "{e}");
        }
    }

    #[test]
    fn a_write_that_does_not_stick_is_caught_by_readback_at_configure() {
        let t = tempfile::tempdir().unwrap();
        fake::beaglebone(t.path(), Naming::Plain).unwrap();
        let mut p = SysfsPwm::open(t.path(), "48302200", 0, Duration::from_millis(10)).unwrap();
        p.configure(20_000_000, 1_500_000).unwrap();
        // A file that takes every write and reads back nothing, as a wedged driver might.
        let duty = p.dir().join("duty_cycle");
        fs::remove_file(&duty).unwrap();
        std::os::unix::fs::symlink("/dev/null", &duty).unwrap();
        let e = p.configure(20_000_000, 1_600_000).unwrap_err();
        assert!(
            matches!(
                e,
                PwmError::Readback {
                    wrote: 1_600_000,
                    ..
                }
            ),
            "{e}"
        );
        // The failed value is not remembered as written.
        assert_eq!(p.duty_ns(), 1_500_000);
    }

    #[test]
    fn duty_writes_reach_the_file_whole_and_a_vanished_node_is_an_error() {
        let t = tempfile::tempdir().unwrap();
        fake::beaglebone(t.path(), Naming::Plain).unwrap();
        let mut p = SysfsPwm::open(t.path(), "48302200", 0, Duration::from_millis(10)).unwrap();
        p.configure(20_000_000, 1_500_000).unwrap();
        let duty = p.dir().join("duty_cycle");
        // A shorter number after a longer one leaves no tail of the old one in a plain file.
        for v in [
            1_400_000, 1_612_345, 1_000_000, 10_000_000, 999_999, 1_000_000,
        ] {
            p.set_duty_ns(v).unwrap();
            assert_eq!(read(&duty), v.to_string());
        }
        // The node replaced by something that cannot be written: the next write says so, and
        // the value is not remembered as written.
        fs::remove_file(&duty).unwrap();
        fs::create_dir(&duty).unwrap();
        let e = p.set_duty_ns(1_100_000).unwrap_err();
        assert!(e.to_string().contains("duty_cycle"), "{e}");
        assert_eq!(p.duty_ns(), 1_000_000);
        let mut buf = [0u8; 20];
        assert_eq!(decimal(0, &mut buf), b"0");
        assert_eq!(decimal(u64::MAX, &mut buf), u64::MAX.to_string().as_bytes());
    }
}
