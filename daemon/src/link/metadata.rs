//! Component information (MAVLink's component-information protocol, as QGroundControl reads it
//! on connecting): COMPONENT_METADATA and COMPONENT_INFORMATION give the MAVLink FTP address and
//! CRC of the general metadata file, which names the parameter metadata file; both are made here
//! at start, from the parameter table, and served in memory in `/component` (see [`super::ftp`]).
//! So QGroundControl's parameter editor shows every parameter — T3_* included — with its
//! description, unit, range and default.

use std::sync::Arc;

use serde_json::json;

use super::ftp::crc32;
use crate::params::{PARAMS, ParamValue};

/// The FTP mount the files are in.
pub const MOUNT: &str = "component";
/// The general metadata file's name.
pub const GENERAL: &str = "general.json";
/// The parameter metadata file's name.
pub const PARAMETERS: &str = "parameters.json";

/// The metadata files and the general file's address and CRC.
#[derive(Debug, Clone)]
pub struct Metadata {
    /// `(name, content)` of each file.
    pub files: Vec<(String, Arc<[u8]>)>,
    /// The general file's CRC32 (MAVLink FTP's).
    pub general_crc: u32,
    /// The general file's address (`mftp://[;comp=1]/component/general.json`).
    pub general_uri: String,
}

fn uri(name: &str) -> String {
    format!("mftp://[;comp={}]/{MOUNT}/{name}", super::COMPONENT_ID)
}

/// The parameter group a name's prefix belongs to (PX4's group names where PX4 has the
/// parameter).
fn group(name: &str) -> &'static str {
    match name.split('_').next().unwrap_or("") {
        "MPC" => "Multicopter Position Control",
        "MC" => "Multicopter Attitude Control",
        "COM" => "Commander",
        "NAV" | "MIS" => "Mission",
        "RTL" => "Return Mode",
        "GF" => "Geofence",
        "BAT" => "Battery Calibration",
        "CAL" | "SENS" => "Sensors",
        "SYS" => "System",
        "FLW" => "Follow target",
        "FD" => "Failure Detector",
        "T3" => "T3 vehicle",
        _ => "Miscellaneous",
    }
}

/// The parameter metadata file (MAVLink's parameter.schema.json, version 1): every parameter of
/// the table with its type, default, range, unit, description and group.
pub fn parameters_json() -> String {
    let params: Vec<serde_json::Value> = PARAMS
        .iter()
        .map(|d| {
            let is_int = matches!(d.default, ParamValue::Int(_));
            let short = d
                .description
                .split(['.', ';', '('])
                .next()
                .unwrap_or(d.description)
                .trim();
            let mut p = json!({
                "name": d.name,
                "type": if is_int { "Int32" } else { "Float" },
                "shortDesc": short,
                "longDesc": d.description,
                "default": d.default.as_f64(),
                "min": d.min,
                "max": d.max,
                "rebootRequired": d.reboot_required,
                "group": group(d.name),
                "decimalPlaces": if is_int { 0 } else { 3 },
            });
            if !d.unit.is_empty() {
                p["units"] = json!(d.unit);
            }
            p
        })
        .collect();
    let doc = json!({
        "version": 1,
        "uid": 1,
        "scope": "Firmware",
        "parameters": params,
    });
    serde_json::to_string_pretty(&doc).unwrap_or_default()
}

impl Metadata {
    /// The files, made once per process (they depend on the parameter table and the version
    /// only; a link setup — or a fuzz input — no longer makes them again).
    pub fn get() -> &'static Self {
        static METADATA: std::sync::OnceLock<Metadata> = std::sync::OnceLock::new();
        METADATA.get_or_init(Self::build)
    }

    /// Makes the files.
    fn build() -> Self {
        let parameters: Arc<[u8]> = Arc::from(parameters_json().into_bytes());
        let general = json!({
            "version": 1,
            "vendorName": "T3 multirotor project",
            "modelName": "T3-multirotor (t3d)",
            "firmwareVersion": format!("{}.0", env!("CARGO_PKG_VERSION")),
            "hardwareVersion": "1.0.0.0",
            "metadataTypes": [
                {
                    "type": mavlink::dialects::common::CompMetadataType::COMP_METADATA_TYPE_PARAMETER as u32,
                    "uri": uri(PARAMETERS),
                    "fileCrc": crc32(0, &parameters),
                }
            ],
        });
        let general: Arc<[u8]> = Arc::from(
            serde_json::to_string_pretty(&general)
                .unwrap_or_default()
                .into_bytes(),
        );
        Self {
            general_crc: crc32(0, &general),
            general_uri: uri(GENERAL),
            files: vec![(GENERAL.into(), general), (PARAMETERS.into(), parameters)],
        }
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)] // test code: a failed unwrap is a failed test
    use super::*;

    #[test]
    fn every_parameter_is_described_with_its_range_and_default() {
        let m = Metadata::get();
        let general: serde_json::Value = serde_json::from_slice(&m.files[0].1).unwrap();
        let types = general["metadataTypes"].as_array().unwrap();
        assert_eq!(types[0]["type"], 1);
        assert_eq!(
            types[0]["uri"],
            "mftp://[;comp=1]/component/parameters.json"
        );
        assert_eq!(types[0]["fileCrc"], crc32(0, &m.files[1].1));
        assert_eq!(m.general_crc, crc32(0, &m.files[0].1));
        let p: serde_json::Value = serde_json::from_slice(&m.files[1].1).unwrap();
        let list = p["parameters"].as_array().unwrap();
        assert_eq!(list.len(), PARAMS.len());
        for (d, j) in PARAMS.iter().zip(list) {
            assert_eq!(j["name"], d.name);
            // (serde_json reads a float back to within an ulp or two.)
            let near = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
            assert!(near(j["min"].as_f64().unwrap(), d.min), "{}", d.name);
            assert!(near(j["max"].as_f64().unwrap(), d.max), "{}", d.name);
            assert!(near(j["default"].as_f64().unwrap(), d.default.as_f64()));
            assert!(!j["shortDesc"].as_str().unwrap().is_empty(), "{}", d.name);
            assert!(j["name"].as_str().unwrap().len() <= 16);
        }
        let t3 = list.iter().filter(|j| j["group"] == "T3 vehicle").count();
        assert!(t3 >= 5, "{t3} T3_* parameters");
    }
}
