//! `msp estimate` on recorded observations: the example file gives the chair angle it was made
//! from, and broken files or detections give clear errors or flagged estimates, never a panic.

mod common;

use common::*;
use std::process::Output;

#[test]
fn the_example_observations_give_the_angle_they_were_made_from() {
    let o = msp(&[
        "estimate",
        "--observations",
        "assets/examples/observations_static.json",
        "--json",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let frames = v["frames"].as_array().unwrap();
    assert_eq!(frames.len(), 10);
    for f in frames {
        let a = f["angle_rad"].as_f64().unwrap();
        assert!((a - 0.6).abs() < 2f64.to_radians(), "angle {a}");
    }
}

#[test]
fn a_malformed_file_is_an_error_with_exit_code_2() {
    let p = write_temp("bad.json", "{\"frames\": [");
    let o = msp(&["estimate", "--observations", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("bad.json"), "{err}");
    assert!(!err.contains("panicked"));
}

fn example() -> serde_json::Value {
    let text =
        std::fs::read_to_string(root().join("assets/examples/observations_static.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn first_frame_tag(out: &Output, id: u64) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    v["frames"][0]["tags"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["id"] == id)
        .cloned()
        .unwrap_or_else(|| panic!("tag {id} not reported"))
}

#[test]
fn an_unknown_tag_is_rejected_by_name_and_flagged() {
    let mut v = example();
    v["frames"][0]["detections"][1]["id"] = serde_json::json!(999);
    let p = write_temp("unknown.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap(), "--json"]);
    let tag = first_frame_tag(&o, 999);
    assert_eq!(tag["used"], false);
    assert_eq!(tag["rejected"]["reason"], "unknown_id");
    let out: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(out["frames"][0]["flags"]
        .to_string()
        .contains("unknown_tags"));
}

#[test]
fn a_non_unit_quaternion_is_rejected_not_renormalised() {
    let mut v = example();
    let id = v["frames"][0]["detections"][0]["id"].as_u64().unwrap();
    v["frames"][0]["detections"][0]["rotation_xyzw"] = serde_json::json!([0.5, 0.5, 0.5, 0.9]);
    let p = write_temp("nonunit.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap(), "--json"]);
    let tag = first_frame_tag(&o, id);
    assert_eq!(tag["used"], false);
    assert!(tag["rejected"].to_string().contains("unit"), "{tag}");
}

#[test]
fn a_nan_in_the_file_is_a_parse_error_naming_the_file() {
    // JSON has no NaN; a writer that emits one gets a clear error, not a wrong angle.
    let text = example().to_string();
    let at = text.find("\"translation\":[").unwrap() + "\"translation\":[".len();
    let broken = format!("{}NaN,{}", &text[..at], &text[at..]);
    let p = write_temp("nan.json", &broken);
    let o = msp(&["estimate", "--observations", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("nan.json") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn a_non_unit_file_camera_quaternion_is_bad_input_named_as_the_files_camera() {
    let mut v = example();
    v["camera_pose"]["rotation_xyzw"] = serde_json::json!([0.0, 0.0, 0.0, 2.0]);
    let p = write_temp("camera_file.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("file level") && err.contains("camera_pose") && err.contains("norm 2"),
        "{err}"
    );
    assert!(
        !err.contains("18446744073709551615") && !err.contains("panicked"),
        "{err}"
    );
}

#[test]
fn a_non_unit_frame_camera_quaternion_names_the_frame() {
    let mut v = example();
    let cam = v["camera_pose"].clone();
    v["frames"][3]["camera_pose"] = cam;
    v["frames"][3]["camera_pose"]["rotation_xyzw"] = serde_json::json!([0.5, 0.5, 0.5, 0.9]);
    let p = write_temp("camera_frame.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("frame 3") && err.contains("camera_pose") && err.contains("norm"),
        "{err}"
    );
    assert!(!err.contains("18446744073709551615"), "{err}");
}

#[test]
fn a_tag_1e300_m_away_is_bad_input_with_the_range_named() {
    let mut v = example();
    v["frames"][2]["detections"][1]["translation"] = serde_json::json!([1e300, 0.0, 1.0]);
    let p = write_temp("far.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr(&o);
    assert!(
        err.contains("frame 2") && err.contains("detection 1") && err.contains("1.000e300"),
        "{err}"
    );
    assert!(err.contains("physical range [0, 20] m"), "{err}");
    // Printed with sensible precision, not 300 digits.
    assert!(!err.contains("0000000000"), "{err}");
}

#[test]
fn a_frame_without_an_estimate_exits_1_and_says_which() {
    let mut v = example();
    // Only back tags in frame 5: the angle is unobservable there.
    let dets: Vec<serde_json::Value> = v["frames"][5]["detections"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["id"].as_u64().unwrap() < 10)
        .cloned()
        .collect();
    v["frames"][5]["detections"] = serde_json::json!(dets);
    let p = write_temp("partial.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap(), "--json"]);
    assert_eq!(o.status.code(), Some(1));
    let err = stderr(&o);
    assert!(
        err.contains("frame 5") && err.contains("unobservable"),
        "{err}"
    );
    let out = json(&o);
    assert_eq!(out["frames_ok"], 9);
    assert_eq!(out["frames"].as_array().unwrap().len(), 10);
}

#[test]
fn per_frame_truth_is_scored() {
    let mut v = example();
    // Frame 0 claims a different angle: its error is reported against its own truth.
    let mut t = v["truth"].clone();
    t["angle"] = serde_json::json!(0.5);
    v["frames"][0]["truth"] = t;
    let p = write_temp("truth.json", &v.to_string());
    let o = msp(&["estimate", "--observations", p.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = json(&o);
    let f0 = &out["frames"][0];
    let e0 = f0["truth_error"]["angle_deg"].as_f64().unwrap();
    assert!((e0 - 0.1f64.to_degrees()).abs() < 1.0, "{e0}");
    let e1 = out["frames"][1]["truth_error"]["angle_deg"]
        .as_f64()
        .unwrap();
    assert!(e1.abs() < 1.0, "{e1}");
    assert!(out["frames"][1]["truth_error"]["base_mm"].as_f64().unwrap() < 10.0);
    assert_eq!(out["truth_summary"]["frames"], 10);
    // The covariance is 7 x 7 and its first entry is the angle variance.
    let c = f0["covariance"].as_array().unwrap();
    assert_eq!(c.len(), 49);
    let std = f0["angle_std_deg"].as_f64().unwrap().to_radians();
    assert!((c[0].as_f64().unwrap() - std * std).abs() < 1e-12);
}
