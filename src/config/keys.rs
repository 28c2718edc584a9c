//! Unknown keys: every key of a config file that its section does not take, found in one pass (not
//! one per try), each with the keys the section takes and the nearest of them.
//!
//! The sections refuse unknown keys themselves (`deny_unknown_fields`), which stops at the first.
//! So each key the defaults do not show is tried alone against the real deserializer: only a key it
//! calls unknown is reported and taken out, and what is left is parsed as usual.

use super::{Config, Problem};
use serde::Deserialize;

/// Removes every unknown key from `table` and returns one problem for each, in file order.
pub(super) fn take_unknown(table: &mut toml::Table) -> Vec<Problem> {
    let schema = toml::Table::try_from(Config::default()).unwrap_or_default();
    let mut found = Vec::new();
    walk(table, Some(&schema), &mut Vec::new(), &mut found);
    found
}

/// Looks at every key of `table` (at `path`), descending into the sub-tables the defaults have.
fn walk(
    table: &mut toml::Table,
    schema: Option<&toml::Table>,
    path: &mut Vec<String>,
    found: &mut Vec<Problem>,
) {
    let keys: Vec<String> = table.keys().cloned().collect();
    for key in keys {
        let known = schema.and_then(|s| s.get(&key));
        if known.is_none() {
            if let Some(takes) = refused_as_unknown(path, &key, &table[&key]) {
                let section_keys = merged(takes, schema);
                found.push(problem(path, &key, table[&key].is_table(), &section_keys));
                table.remove(&key);
                continue;
            }
        }
        if let Some(toml::Value::Table(sub)) = table.get_mut(&key) {
            path.push(key.clone());
            walk(sub, known.and_then(toml::Value::as_table), path, found);
            path.pop();
        }
    }
}

/// Tries `key = value` alone at `path`: `Some(the keys serde names for that section)` when it is
/// refused as an unknown field, `None` when it is taken (or refused for another reason).
fn refused_as_unknown(path: &[String], key: &str, value: &toml::Value) -> Option<Vec<String>> {
    let mut probe = toml::Table::new();
    probe.insert(key.to_string(), value.clone());
    for section in path.iter().rev() {
        let mut outer = toml::Table::new();
        outer.insert(section.clone(), toml::Value::Table(probe));
        probe = outer;
    }
    let message = Config::deserialize(toml::Value::Table(probe))
        .err()?
        .to_string();
    let at = message.find("unknown field")?;
    // The deserializer adds "in `camera`" on a line of its own: the list is the first line's.
    let first_line = message[at..].lines().next().unwrap_or_default();
    let listed = first_line
        .split_once("expected")
        .map(|(_, list)| backticked(list))
        .unwrap_or_default();
    Some(listed)
}

/// The words between backticks in `text`.
fn backticked(text: &str) -> Vec<String> {
    text.split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect()
}

/// The keys serde listed, and those the defaults show (a section with flattened parts lists none).
fn merged(mut takes: Vec<String>, schema: Option<&toml::Table>) -> Vec<String> {
    takes.extend(schema.into_iter().flat_map(|s| s.keys().cloned()));
    takes.sort();
    takes.dedup();
    takes
}

/// `camera.widht: unknown key; did you mean `width`? [camera] takes: ...`.
fn problem(path: &[String], key: &str, is_table: bool, takes: &[String]) -> Problem {
    let full = path
        .iter()
        .map(String::as_str)
        .chain([key])
        .collect::<Vec<_>>()
        .join(".");
    let what = if is_table {
        format!("unknown section [{full}]")
    } else {
        "unknown key".to_string()
    };
    let hint = nearest(key, takes)
        .map(|k| format!("; did you mean `{k}`?"))
        .unwrap_or_default();
    let section = if path.is_empty() {
        "the top level".to_string()
    } else {
        format!("[{}]", path.join("."))
    };
    Problem::new(
        &full,
        format!("{full}: {what}{hint} {section} takes: {}", takes.join(", ")),
    )
}

/// The key nearest to `typo`, when it is near enough to be what was meant (a swap or slip of a
/// letter or two, not a different word).
fn nearest<'a>(typo: &str, keys: &'a [String]) -> Option<&'a str> {
    let allowed = (typo.chars().count() / 3).clamp(1, 3);
    keys.iter()
        .map(|k| (strsim::damerau_levenshtein(typo, k), k.as_str()))
        .filter(|&(d, _)| d <= allowed)
        .min_by_key(|&(d, _)| d)
        .map(|(_, k)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unknown(text: &str) -> (Vec<Problem>, toml::Table) {
        let mut t: toml::Table = toml::from_str(text).unwrap();
        let p = take_unknown(&mut t);
        (p, t)
    }

    #[test]
    fn three_typos_are_found_at_once_each_with_its_section_and_nearest_key() {
        let (p, left) = unknown(
            "[camera]\nwidht = 640\nheight = 480\n[laser]\ngate_on_targte = true\n[veiw]\nenabled = true\n",
        );
        let keys: Vec<&str> = p.iter().map(|p| p.key.as_str()).collect();
        assert_eq!(keys, ["camera.widht", "laser.gate_on_targte", "veiw"]);
        let m: Vec<&str> = p.iter().map(|p| p.message.as_str()).collect();
        assert!(m[0].contains("did you mean `width`?"), "{}", m[0]);
        assert!(
            m[0].contains("[camera] takes: ") && m[0].contains("device"),
            "{}",
            m[0]
        );
        // [laser] flattens the driver's settings: its list comes from the defaults.
        assert!(m[1].contains("did you mean `gate_on_target`?"), "{}", m[1]);
        assert!(
            m[1].contains("[laser] takes: ") && m[1].contains("port"),
            "{}",
            m[1]
        );
        assert!(m[2].contains("unknown section [veiw]"), "{}", m[2]);
        assert!(m[2].contains("did you mean `view`?") && m[2].contains("the top level takes: "));
        // What is left parses, and keeps the good keys.
        let c = Config::deserialize(toml::Value::Table(left)).unwrap();
        assert_eq!(c.camera.height, 480);
    }

    #[test]
    fn keys_the_defaults_leave_out_are_not_called_unknown() {
        // Optional keys (no default value) and free-form maps (camera controls).
        let text =
            "model = \"m.json\"\nverifier = \"v.json\"\n[camera]\ndevice = \"/dev/video0\"\n\
                    [camera.controls]\n\"Exposure, Auto\" = 1\n[sync]\nled_roi = [0, 0, 8, 8]\n\
                    [ball]\ndiameter_m = 0.3\nrange_m = [5.0, 30.0]\n";
        let (p, _) = unknown(text);
        assert!(p.is_empty(), "{p:?}");
        let shipped = include_str!("../../firmware/balltrack.toml");
        assert!(unknown(shipped).0.is_empty());
    }

    #[test]
    fn a_far_off_word_gets_the_list_but_no_guess() {
        let (p, _) = unknown("[log]\ncompression = true\n");
        assert_eq!(p.len(), 1);
        assert!(!p[0].message.contains("did you mean"), "{}", p[0].message);
        assert!(
            p[0].message.contains("[log] takes: dir, "),
            "{}",
            p[0].message
        );
    }
}
