//! Two pipelines with different run ids side by side on one machine, with the same estimator
//! name: each monitor sees only its own radar samples and its own estimator process.

use std::time::Duration;

use pipeline_tests::Pipeline;

const LONG: Duration = Duration::from_secs(120);

fn start(p: &mut Pipeline, duration: &str, scenario: &str) {
    let run = p.run_id.clone();
    let out = p.out_dir().to_string_lossy().into_owned();
    p.spawn(
        "monitor",
        "monitor",
        &[
            "--run-id",
            &run,
            "--out",
            &out,
            "--expect-estimators",
            "iso",
            "--quiet",
            "--timeout-s",
            "100",
        ],
    );
    p.spawn(
        "iso",
        "estimator-run",
        &[
            "--algo",
            "luenberger",
            "--name",
            "iso",
            "--run-id",
            &run,
            "--scenario",
            scenario,
        ],
    );
    p.spawn(
        "emulator",
        "sensor-emulator",
        &[
            "--run-id",
            &run,
            "--scenario",
            scenario,
            "--duration",
            duration,
            "--wait-for-subscribers",
            "2",
        ],
    );
}

#[test]
fn two_run_ids_side_by_side_do_not_see_each_other() {
    let mut a = Pipeline::new("iso-a");
    let mut b = Pipeline::new("iso-b");
    start(&mut a, "1.0", "lane_change");
    start(&mut b, "1.5", "lane_change");
    for p in [&mut a, &mut b] {
        assert_eq!(p.wait("emulator", LONG), 0, "{}", p.log("emulator"));
        assert_eq!(p.wait("monitor", LONG), 0, "{}", p.log("monitor"));
        assert_eq!(p.stop("iso"), 0, "{}", p.log("iso"));
    }
    let (ra, rb) = (a.report(), b.report());
    for (r, samples, run) in [(&ra, 1001u64, &a.run_id), (&rb, 1501, &b.run_id)] {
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
