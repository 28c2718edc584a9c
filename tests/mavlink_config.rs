//! The `[mavlink]` section of the config file: read, defaulted, and checked.

use balltrack::config::Config;

#[test]
fn a_mavlink_section_is_read_and_the_rest_defaulted() {
    let c: Config = toml::from_str("[mavlink]\nport = \"/dev/ttyS4\"\nbaud = 57600\n").unwrap();
    assert_eq!(c.mavlink.port, "/dev/ttyS4");
    assert_eq!(c.mavlink.baud, 57_600);
    assert_eq!(c.mavlink.timesync_ms, 1000);
    assert!(
        c.problems().iter().all(|p| !p.message.contains("mavlink")),
        "{:?}",
        c.problems()
    );
}

#[test]
fn a_bad_mavlink_value_is_a_named_problem_and_an_unknown_key_an_error() {
    let c: Config = toml::from_str("[mavlink]\nbaud = 12345\n").unwrap();
    assert!(
        c.problems()
            .iter()
            .any(|p| p.message.contains("mavlink.baud = 12345")),
        "{:?}",
        c.problems()
    );
    let e = toml::from_str::<Config>("[mavlink]\nbuad = 57600\n").unwrap_err();
    assert!(e.to_string().contains("buad"), "{e}");
}

#[test]
fn no_section_means_no_link() {
    let c: Config = toml::from_str("").unwrap();
    assert!(c.mavlink.endpoint().is_none());
}

#[test]
fn the_version_reads_as_auto_1_or_2_and_anything_else_is_refused_by_name() {
    use gimbal::mavlink::LinkVersion;
    let v = |t: &str| toml::from_str::<Config>(&format!("[mavlink]\nversion = {t}\n"));
    assert_eq!(v("\"1\"").unwrap().mavlink.version, LinkVersion::V1);
    assert_eq!(v("\"2\"").unwrap().mavlink.version, LinkVersion::V2);
    assert_eq!(v("\"auto\"").unwrap().mavlink.version, LinkVersion::Auto);
    assert_eq!(v("\"auto\"").unwrap().mavlink, Config::default().mavlink);
    let e = v("\"3\"").err().unwrap().to_string();
    assert!(e.contains("version") && e.contains("auto"), "{e}");
    assert!(v("2").is_err(), "a number, not a string");
}
