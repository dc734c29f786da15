//! The `msp bench` commands keep reporting the fields BENCHMARKS.md and the issues name (run
//! here on small samples; the figures themselves are measured in release builds, not here).

mod common;

use common::*;

fn bench(args: &[&str]) -> serde_json::Value {
    let o = msp(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
    json(&o)
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` missing or not a number in {v}"))
}

#[test]
fn bench_ik_reports_success_median_p99_and_the_k_ratio() {
    let v = bench(&["bench", "ik", "--targets", "30", "--json"]);
    let rate = number(&v, "success_rate");
    assert!((0.9..=1.0).contains(&rate), "{rate}");
    assert!(number(&v, "median_us") > 0.0 && number(&v, "p99_us") >= number(&v, "median_us"));
    assert!(number(&v, "k_over_msp_median") > 0.0);
    assert_eq!(v["arms"].as_array().unwrap().len(), 2);
}

#[test]
fn bench_fk_and_collision_report_their_figures() {
    let fk = bench(&["bench", "fk", "--states", "50", "--json"]);
    assert!(number(&fk, "both_arms_fk_ns") > 0.0);
    let c = bench(&["bench", "collision", "--states", "50", "--json"]);
    assert!(number(&c, "median_us_random_states") > 0.0);
    assert!(number(&c, "checked_pairs") > 100.0);
}

#[test]
fn bench_estimate_reports_time_and_accuracy() {
    let v = bench(&["bench", "estimate", "--samples", "50", "--json"]);
    assert!(number(&v, "us_per_estimate") > 0.0);
    assert!(number(&v, "rms_deg") <= 0.5, "{v}");
    assert!(number(&v, "max_deg") <= 2.0, "{v}");
}

#[test]
fn bench_plan_reports_both_searches_and_the_step_count() {
    let v = bench(&["bench", "plan", "--runs", "1", "--json"]);
    assert!(number(&v, "astar_median_ms") > 0.0);
    assert!(number(&v, "bfs_median_ms") > 0.0);
    assert_eq!(v["steps"], v["bfs_steps"]);
    assert_eq!(v["steps"], 6);
    // the planner's own default, reported with the times it explains
    assert_eq!(
        v["rrt_candidates"],
        planner::motion::FreePathConfig::default().candidates
    );
}

#[test]
fn bench_replan_reports_each_set_cold_and_warm_with_its_reuse() {
    let v = bench(&["bench", "replan", "--rounds", "1", "--json"]);
    assert_eq!(v["set"], "slip");
    for key in [
        "replan_p50_ms",
        "replan_max_ms",
        "cold_p50_ms",
        "warm_p50_ms",
    ] {
        assert!(number(&v, key) > 0.0, "{key}: {v}");
    }
    assert_eq!(v["warm_p50_ms"], v["slip"]["warm_p50_ms"]);
    // a slip replan starts on the plan the warm planner answered: it joins it
    let slip = &v["slip"];
    assert_eq!(slip["requests"], 3, "{v}");
    assert_eq!(slip["warm_reused"], 3, "{v}");
    assert_eq!(v["exact"]["warm_reused"], v["exact"]["requests"], "{v}");
    // reused answers pass the validator wherever the searched ones do
    for set in ["exact", "slip", "perturbed", "at_grasp"] {
        assert_eq!(v[set]["warm_valid"], v[set]["cold_valid"], "{set}: {v}");
    }
    assert_eq!(v["exact"]["warm_valid"], 6, "{v}");
    // the arm left at the grasp pose, open: its fingers may touch the tube it approached, and
    // the planner answers (it retreats along the approach first), cold and warm
    let at_grasp = &v["at_grasp"];
    assert_eq!(at_grasp["requests"], 3, "{v}");
    assert_eq!(at_grasp["cold_ok"], 3, "{v}");
    assert_eq!(at_grasp["warm_ok"], 3, "{v}");
    assert!(number(&v, "reuse_angle_displacement_mm") < 3.0, "{v}");
}

#[test]
fn bench_executor_reports_compute_allocations_lateness_and_the_fold_ratio() {
    let v = bench(&[
        "bench",
        "executor",
        "--seconds",
        "0.2",
        "--no-load",
        "--json",
    ]);
    for key in [
        "compute_p99_us",
        "allocations_per_cycle",
        "lateness_p99_us",
        "cyclictest_p99_us",
    ] {
        assert!(number(&v, key) >= 0.0, "{key}");
    }
    assert_eq!(number(&v, "allocations_per_cycle"), 0.0);
    assert!(
        v.get("loaded").is_none(),
        "--no-load still measured the loaded case"
    );
    let fold = &v["fold"];
    assert!(number(fold, "duration_s") > number(fold, "lower_bound_s"));
    assert!(number(fold, "ratio") > 1.0);
    // the rest-to-rest bound is tighter than the velocity bound, and the executor cannot beat it
    assert!(number(fold, "rest_bound_s") >= number(fold, "lower_bound_s"));
    assert!(number(fold, "path_bound_s") >= number(fold, "rest_bound_s"));
    assert!(number(fold, "duration_s") >= number(fold, "path_bound_s"));
    // the stretches between rests cover the steps in order, once, and share out each figure
    let stretches = fold["stretches"].as_array().expect("fold.stretches");
    let steps = fold["per_step"].as_array().expect("fold.per_step").len() as u64;
    let mut next = 0;
    for st in stretches {
        let range = st["steps"].as_array().expect("a stretch's steps");
        let (first, last) = (range[0].as_u64().unwrap(), range[1].as_u64().unwrap());
        assert_eq!(first, next, "{st}");
        assert!(last >= first, "{st}");
        next = last + 1;
        assert!(
            number(st, "executed_s") >= number(st, "path_bound_s"),
            "{st}"
        );
        assert!(
            number(st, "path_bound_s") >= number(st, "rest_bound_s"),
            "{st}"
        );
        assert!(
            number(st, "rest_bound_s") >= number(st, "lower_bound_s"),
            "{st}"
        );
    }
    assert_eq!(next, steps, "every step in a stretch");
    for (part, total) in [
        ("executed_s", "duration_s"),
        ("lower_bound_s", "lower_bound_s"),
        ("rest_bound_s", "rest_bound_s"),
        ("path_bound_s", "path_bound_s"),
    ] {
        let sum: f64 = stretches.iter().map(|st| number(st, part)).sum();
        // the duration counts whole cycles, each step ends in the first at or after its time
        let tol = if part == "executed_s" { 0.01 } else { 1e-9 };
        assert!(
            (sum - number(fold, total)).abs() <= tol * number(fold, total).max(1.0),
            "{part}: {sum} against {total} {}",
            number(fold, total)
        );
    }
}
