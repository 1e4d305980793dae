//! Two pipelines with different run ids side by side on one machine, with the same estimator
//! name: each monitor sees only its own radar samples and its own estimator process.
#![allow(
    clippy::unwrap_used,
    clippy::too_many_lines,
    reason = "a test fails by panicking, and a scenario reads best as one function"
)]

use estimator_core::estimate::Algo;
use pipeline_tests::{TestPipeline, TestRun};

fn start(tag: &str, duration: &str) -> TestPipeline {
    let mut t = TestRun::new(tag);
    t.estimator_args(&["--scenario", "lane_change"]);
    t.estimator("iso", Algo::Luenberger);
    t.emulator(&["--scenario", "lane_change", "--duration", duration]);
    t.start()
}

#[test]
fn two_run_ids_side_by_side_do_not_see_each_other() {
    let mut a = start("iso-a", "1.0");
    let mut b = start("iso-b", "1.5");
    for p in [&mut a, &mut b] {
        p.finish_ok();
    }
    let (ra, rb) = (a.report(), b.report());
    for (r, samples, run) in [(&ra, 1001u64, a.run_id()), (&rb, 1501, b.run_id())] {
        assert_eq!(r["run_id"], run.as_str());
        assert_eq!(r["radar"]["samples"].as_u64(), Some(samples), "{r}");
        assert_eq!(r["radar"]["received"].as_u64(), Some(samples), "{r}");
        assert_eq!(r["complete"], true);
        let names: Vec<&String> = r["estimators"].as_object().unwrap().keys().collect();
        assert_eq!(names, vec!["iso"], "{r}");
        assert_eq!(r["estimators"]["iso"]["estimates"].as_u64(), Some(samples));
        assert_eq!(r["estimators"]["iso"]["duplicates"].as_u64(), Some(0));
        let procs = r["slots"]["slots"]["iso"]["processes"].as_array().unwrap();
        assert_eq!(procs.len(), 1, "one estimator process per run: {r}");
        assert_eq!(
            r["slots"]["radar_faults"]["duplicate_seq"].as_u64(),
            Some(0)
        );
    }
    let pid = |r: &serde_json::Value| r["slots"]["slots"]["iso"]["processes"][0]["pid"].as_u64();
    assert_ne!(pid(&ra), pid(&rb));
}
