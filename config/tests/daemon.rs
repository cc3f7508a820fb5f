//! The daemon's settings: the embedded default, overlays, and errors that name file and key.

use t3_config::daemon::{Identity, LinkMode, LinkSettings};
use t3_config::{ConfigError, DaemonSettings};

fn err(text: &str) -> (String, String) {
    match DaemonSettings::from_toml_str(text, "t3d.toml") {
        Err(e @ ConfigError::Key { .. }) => (e.key().unwrap_or("").to_owned(), e.to_string()),
        Err(e) => (String::new(), e.to_string()),
        Ok(s) => panic!("accepted: {s:?}"),
    }
}

#[test]
fn the_default_is_px4_sitl() {
    let s = DaemonSettings::default();
    assert_eq!(s.identity, Identity::Px4);
    assert_eq!(s.system_id, 1);
    assert_eq!(s.links.len(), 3);
    assert!(matches!(
        &s.links[0],
        LinkSettings::Udp { bind, peer: Some(p), mode: LinkMode::Gcs }
            if bind.port() == 18570 && p.port() == 14550
    ));
    assert!(matches!(
        &s.links[1],
        LinkSettings::Udp { peer: Some(p), mode: LinkMode::Onboard, .. } if p.port() == 14540
    ));
    assert!(matches!(&s.links[2], LinkSettings::Tcp { bind, .. } if bind.port() == 5760));
    assert_eq!(s.vehicle, t3_config::Vehicle::default());
}

#[test]
fn a_file_overlays_any_subset() {
    let s = DaemonSettings::from_toml_str(
        r#"
identity = "generic"
[home]
lat_deg = 46.0
[vehicle.fp]
mass = 1.5
[params]
MPC_XY_P = 2.0
[[links]]
type = "serial"
port = "/dev/ttyUSB0"
baud = 57600
mode = "gcs"
"#,
        "t3d.toml",
    )
    .unwrap();
    assert_eq!(s.identity, Identity::Generic);
    assert_eq!(s.home.lat_deg, 46.0);
    assert_eq!(s.home.lon_deg, 8.545594);
    assert_eq!(s.vehicle.fp.mass, 1.5);
    assert_eq!(s.vehicle.tgp.mass, t3_config::Vehicle::default().tgp.mass);
    assert_eq!(s.params["MPC_XY_P"], 2.0);
    // An array replaces the default whole.
    assert_eq!(
        s.links,
        vec![LinkSettings::Serial {
            port: "/dev/ttyUSB0".into(),
            baud: 57600,
            mode: LinkMode::Gcs
        }]
    );
}

#[test]
fn errors_name_the_file_and_the_key() {
    let cases = [
        ("identity = \"ardupilot\"\n", "identity"),
        ("speed = -2.0\n", "speed"),
        ("system_id = 0\n", "system_id"),
        ("system_id = 300\n", "system_id"),
        ("bogus = 1\n", ""),
        ("[home]\nlat_deg = 95.0\n", "home"),
        ("[home]\nheight = 3\n", "home"),
        ("[vehicle.fp]\nmass = -1.0\n", "vehicle.fp.mass"),
        ("[vehicle.fp]\nmas = 1.0\n", "vehicle.fp"),
        (
            "[[links]]\ntype = \"udp\"\nbind = \"nowhere\"\nmode = \"gcs\"\n",
            "links[0].bind",
        ),
        (
            "[[links]]\ntype = \"carrier-pigeon\"\nmode = \"gcs\"\n",
            "links[0].type",
        ),
        (
            "[[links]]\ntype = \"udp\"\nmode = \"gcs\"\n",
            "links[0].bind",
        ),
        (
            "[[links]]\ntype = \"tcp\"\nbind = \"0.0.0.0:1\"\nbaud = 9600\nmode = \"gcs\"\n",
            "links[0].baud",
        ),
        (
            "[[links]]\ntype = \"serial\"\nport = \"\"\nbaud = 57600\nmode = \"gcs\"\n",
            "links[0].port",
        ),
        ("links = []\n", "links"),
        ("[params]\nMPC_XY_P = \"fast\"\n", "params.MPC_XY_P"),
    ];
    for (text, key) in cases {
        let (k, message) = err(text);
        assert!(message.starts_with("t3d.toml"), "{text:?}: {message}");
        assert!(
            k.starts_with(key),
            "{text:?}: key {k:?}, want {key:?}: {message}"
        );
    }
    // A syntax error carries the line.
    let (_, message) = err("speed = = 1\n");
    assert!(message.contains("line 1"), "{message}");
}

#[test]
fn signing_is_per_link_over_a_default() {
    use t3_config::daemon::{LinkSecurity, SigningMode};
    let s = DaemonSettings::from_toml_str(
        r#"
[mavlink.signing]
key_file = "/var/lib/t3d/signing.key"
require = true
[[links]]
type = "udp"
bind = "0.0.0.0:14550"
mode = "gcs"
[[links]]
type = "serial"
port = "/dev/ttyACM0"
baud = 115200
mode = "gcs"
signing = "sign"
secure = true
"#,
        "t3d.toml",
    )
    .unwrap();
    let g = s.signing.as_ref().unwrap();
    assert_eq!(
        g.key_file.as_deref(),
        Some(std::path::Path::new("/var/lib/t3d/signing.key"))
    );
    assert!(g.require);
    assert_eq!(
        s.link_security,
        vec![
            LinkSecurity {
                signing: SigningMode::Require,
                secure: false
            },
            LinkSecurity {
                signing: SigningMode::Sign,
                secure: true
            },
        ]
    );
    // Without [mavlink.signing] nothing signs; a link that asks for it is an error.
    assert!(DaemonSettings::default().signing.is_none());
    let (key, msg) = err(r#"
[[links]]
type = "udp"
bind = "0.0.0.0:14550"
mode = "gcs"
signing = "require"
"#);
    assert_eq!(key, "links[0].signing", "{msg}");
    let (_, msg) = err(r#"
[mavlink.signing]
require = "yes"
"#);
    assert!(msg.contains("require"), "{msg}");
}
