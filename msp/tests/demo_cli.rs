//! `msp demo`, the main job, as a newcomer runs it: both plans found and independently valid,
//! the fold with its mid-motion regrasp, and the reachability map that explains it.

mod common;

use common::*;

#[test]
fn the_demo_plans_and_validates_fold_and_unfold() {
    let o = msp(&["demo", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v = json(&o);
    for name in ["fold", "unfold"] {
        let p = &v[name];
        assert_eq!(p["found"], true, "{name}");
        assert_eq!(
            p["validation"]["valid"], true,
            "{name}: {}",
            p["validation"]
        );
        assert!(p["regrasps_mid_motion"].as_u64().unwrap() >= 1, "{name}");
    }
    // The map shows why: from-above seat grasps reachable unfolded, from-below ones only lifted.
    let cells = v["map"]["cells"].as_array().unwrap();
    let ok = |grasp_prefix: &str, angle: f64| {
        cells.iter().any(|c| {
            c["grasp"].as_str().unwrap().starts_with(grasp_prefix)
                && (c["angle"].as_f64().unwrap() - angle).abs() < 1e-9
                && c["result"] == "ok"
        })
    };
    assert!(ok("seat_front_top", 0.0));
    assert!(!ok("seat_front_bottom", 0.0));
    assert!(ok("seat_front_bottom", 1.45));
    assert!(!ok("seat_front_top", 1.45));
}
