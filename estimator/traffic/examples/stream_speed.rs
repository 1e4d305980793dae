//! Measures the scan generator on a scale scene: `cargo run --release -p traffic --example
//! stream_speed -- [N_VEHICLES] [RATE_HZ]` (default 10 000 vehicles at 10 Hz, 60 s). Prints the
//! generation time, the time per scan (mean, max) against the scan period, and the resident
//! memory (VmRSS) after 10 %, 50 % and 100 % of the scans, which stays flat.

use std::time::Instant;

fn vm_rss_kib() -> Option<u64> {
    let s = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = s.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map_or(Ok(10_000), |a| a.parse())?;
    let rate_hz: f64 = args.next().map_or(Ok(10.0), |a| a.parse())?;
    let t0 = Instant::now();
    let scene = traffic::builtin::scale_scene(n, rate_hz, 1)?;
    let gen_s = t0.elapsed().as_secs_f64();
    let n_scans = scene.n_scans();
    let period_s = scene.radar.period_s();
    println!(
        "scene {}: {} vehicles, {} scans at {} Hz, clutter {:.1}/scan, truth step {} s; generated in {:.3} s",
        scene.name,
        scene.vehicles.len(),
        n_scans,
        rate_hz,
        scene.radar.clutter_per_scan,
        scene.truth_step_s(),
        gen_s
    );
    let mut stream = traffic::ScanStream::new(scene, 7)?;
    let (mut sum_s, mut max_s) = (0.0f64, 0.0f64);
    let (mut dets, mut truth) = (0usize, 0usize);
    let mut k = 0u64;
    let t_all = Instant::now();
    loop {
        let t = Instant::now();
        let Some(scan) = stream.next_scan() else {
            break;
        };
        let scan = scan?;
        let dt = t.elapsed().as_secs_f64();
        sum_s += dt;
        max_s = max_s.max(dt);
        dets += scan.detections.len();
        truth += scan.truth.len();
        k += 1;
        if k == n_scans / 10 || k == n_scans / 2 || k == n_scans {
            println!(
                "after {k} scans: VmRSS {} KiB, {} vehicles present",
                vm_rss_kib().unwrap_or(0),
                stream.n_present()
            );
        }
    }
    println!(
        "{k} scans in {:.3} s wall: mean {:.3} ms, max {:.3} ms per scan (period {:.1} ms): {:.1}x real time; {:.0} detections and {:.0} truth rows per scan",
        t_all.elapsed().as_secs_f64(),
        1e3 * sum_s / k as f64,
        1e3 * max_s,
        1e3 * period_s,
        period_s * k as f64 / sum_s,
        dets as f64 / k as f64,
        truth as f64 / k as f64
    );
    Ok(())
}
