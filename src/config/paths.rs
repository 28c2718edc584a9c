//! The one rule for paths in a configuration: a relative path **written in a config file** is
//! relative to the directory of that file, wherever balltrack is run from. A path left out takes its
//! built-in default, which is absolute (`pwm.root = "/sys"`) or, for `log.dir = "logs"` only,
//! relative to the working directory. Empty means "not set" (`laser.port = ""`: no laser).

use super::Config;
use std::path::{Path, PathBuf};

/// One path setting as it will be used.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PathSetting {
    /// The key (`camera.input`).
    pub key: &'static str,
    /// The path as used; relative only for a default relative to the working directory.
    pub path: PathBuf,
    /// Written in the file (true) or the built-in default (false).
    pub written: bool,
}

/// A path field of the config, whatever its type.
enum Slot<'a> {
    Path(&'a mut PathBuf),
    Optional(&'a mut Option<PathBuf>),
    Text(&'a mut String),
}

impl Slot<'_> {
    /// The path, when set (not empty).
    fn value(&self) -> Option<PathBuf> {
        let p = match self {
            Slot::Path(p) => Some((**p).clone()),
            Slot::Optional(p) => (**p).clone(),
            Slot::Text(s) => Some(PathBuf::from(s.as_str())),
        };
        p.filter(|p| !p.as_os_str().is_empty())
    }

    fn set(&mut self, to: PathBuf) {
        match self {
            Slot::Path(p) => **p = to,
            Slot::Optional(p) => **p = Some(to),
            Slot::Text(s) => **s = to.to_string_lossy().into_owned(),
        }
    }
}

/// Every path field of the config under its key (section, name).
fn slots(c: &mut Config) -> Vec<((&'static str, &'static str), Slot<'_>)> {
    vec![
        (("camera", "input"), Slot::Path(&mut c.camera.input)),
        (("camera", "device"), Slot::Optional(&mut c.camera.device)),
        (("", "model"), Slot::Optional(&mut c.model)),
        (("", "lut"), Slot::Optional(&mut c.lut)),
        (("", "verifier"), Slot::Optional(&mut c.verifier)),
        (("pwm", "root"), Slot::Path(&mut c.pwm.root)),
        (("laser", "port"), Slot::Text(&mut c.laser.port)),
        (("log", "dir"), Slot::Path(&mut c.log.dir)),
    ]
}

fn is_written(table: &toml::Table, (section, name): (&str, &str)) -> bool {
    if section.is_empty() {
        table.contains_key(name)
    } else {
        table
            .get(section)
            .and_then(|s| s.as_table())
            .is_some_and(|s| s.contains_key(name))
    }
}

fn key_name((section, name): (&'static str, &'static str)) -> &'static str {
    match (section, name) {
        ("camera", "input") => "camera.input",
        ("camera", "device") => "camera.device",
        ("pwm", "root") => "pwm.root",
        ("laser", "port") => "laser.port",
        ("log", "dir") => "log.dir",
        _ => name,
    }
}

/// Applies the rule to a config parsed from `table`, the text of the file in directory `base`:
/// every relative path written there is joined to `base`. Returns every path setting that is set.
pub(super) fn resolve(c: &mut Config, table: &toml::Table, base: &Path) -> Vec<PathSetting> {
    let mut out = Vec::new();
    for (key, mut slot) in slots(c) {
        let written = is_written(table, key);
        let Some(p) = slot.value() else { continue };
        let path = if written && p.is_relative() {
            base.join(p)
        } else {
            p
        };
        slot.set(path.clone());
        out.push(PathSetting {
            key: key_name(key),
            path,
            written,
        });
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str, base: &str) -> (Config, Vec<PathSetting>) {
        let table: toml::Table = toml::from_str(text).unwrap();
        let mut c: Config = toml::from_str(text).unwrap();
        let s = resolve(&mut c, &table, Path::new(base));
        (c, s)
    }

    #[test]
    fn every_relative_path_written_in_the_file_is_relative_to_it_and_defaults_are_not() {
        let text = "model = \"m.json\"\nlut = \"/abs/m.lut\"\nverifier = \"v/v.json\"\n\
                    [camera]\ninput = \"rec\"\ndevice = \"dev/video0\"\n[pwm]\nroot = \"fakesys\"\n\
                    [laser]\nport = \"pty\"\n[log]\ndir = \"../logs\"\n";
        let (c, s) = load(text, "/etc/bt");
        assert_eq!(c.camera.input, Path::new("/etc/bt/rec"));
        assert_eq!(
            c.camera.device.as_deref(),
            Some(Path::new("/etc/bt/dev/video0"))
        );
        assert_eq!(c.model.as_deref(), Some(Path::new("/etc/bt/m.json")));
        assert_eq!(c.lut.as_deref(), Some(Path::new("/abs/m.lut")));
        assert_eq!(c.verifier.as_deref(), Some(Path::new("/etc/bt/v/v.json")));
        assert_eq!(c.pwm.root, Path::new("/etc/bt/fakesys"));
        assert_eq!(c.laser.port, "/etc/bt/pty");
        assert_eq!(c.log.dir, Path::new("/etc/bt/../logs"));
        assert_eq!(s.len(), 8);
        assert!(s.iter().all(|p| p.written));

        // Nothing written: the defaults as they are (log.dir relative to the working directory),
        // unset paths (no input, no laser port) not listed.
        let (c, s) = load("", "/etc/bt");
        assert_eq!(c.log.dir, Path::new("logs"));
        assert_eq!(c.pwm.root, Path::new("/sys"));
        let keys: Vec<_> = s.iter().map(|p| (p.key, p.written)).collect();
        assert_eq!(keys, [("pwm.root", false), ("log.dir", false)]);
    }
}
