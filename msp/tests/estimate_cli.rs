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
