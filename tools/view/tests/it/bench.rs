//! The benchmark (not a timed test; `#[ignore]`d, run by hand):
//! `HSC_TEST_ONLY=1 scripts/test -p hsc-view-tool --test it bench -- --ignored --nocapture`.
//! Frame age p50/p95 (state utime → paint, measured by the page and reported back), bytes per
//! second per client, hsc-view's CPU with 1 and with 4 pages.

use std::time::{Duration, Instant};

use hsc_lcmtypes::hsc::trial_cmd_t;

use crate::cdp::Browser;
use crate::support::{Bus, Rig, require_netns, root, serial};

/// hsc-view's CPU time (user + system), s, from /proc.
fn cpu_s(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap_or_default();
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<f64> = rest
        .split_whitespace()
        .map(|x| x.parse().unwrap_or(0.0))
        .collect();
    // Fields 14 and 15 (utime, stime) are 12 and 13 after the ')'.
    (f.get(11).copied().unwrap_or(0.0) + f.get(12).copied().unwrap_or(0.0)) / 100.0
}

fn measure(rig: &Rig, b: &mut Browser, secs: u64) -> (f64, Vec<(String, f64, f64, f64)>) {
    let pid = rig.view.0.id();
    let s0 = rig.stats();
    let c0 = cpu_s(pid);
    let t0 = Instant::now();
    b.pump(Duration::from_secs(secs));
    let cpu = (cpu_s(pid) - c0) / t0.elapsed().as_secs_f64() * 100.0;
    let s1 = rig.stats();
    let dt = t0.elapsed().as_secs_f64();
    let mut per = Vec::new();
    for c in s1["clients"].as_array().cloned().unwrap_or_default() {
        let before = s0["clients"]
            .as_array()
            .and_then(|a| a.iter().find(|x| x["id"] == c["id"]).cloned())
            .map_or(0.0, |x| x["bytes"].as_f64().unwrap_or(0.0));
        per.push((
            c["role"].as_str().unwrap_or("").to_string(),
            (c["bytes"].as_f64().unwrap_or(0.0) - before) / dt,
            c["page"]["age_p50_ms"].as_f64().unwrap_or(f64::NAN),
            c["page"]["age_p95_ms"].as_f64().unwrap_or(f64::NAN),
        ));
    }
    (cpu, per)
}

#[test]
#[ignore = "a benchmark: run by hand with --ignored --nocapture"]
fn bench_frame_age_bytes_and_cpu() {
    let _g = serial();
    require_netns();
    let scn = root().join("drive/examples/scenarios/curvy-coop.toml");
    let rig = Rig::start(17869, &scn, &[]);
    let mut bus = Bus::new(&rig.url);
    bus.pump(Duration::from_millis(500));
    bus.command(trial_cmd_t::CMD_ARM, 1, "B01");
    bus.command(trial_cmd_t::CMD_START_TRIAL, 1, "B01");
    let mut b = Browser::launch();
    let ds = "document.body.dataset";
    let driver = b.open(&format!("{}/", rig.base), 1280, 720);
    assert!(b.wait(
        &driver,
        Duration::from_secs(20),
        &format!("+{ds}.frames > 30")
    ));
    let (cpu1, per1) = measure(&rig, &mut b, 10);
    println!("1 page (driver, foreground): hsc-view CPU {cpu1:.1} %");
    for (role, bps, p50, p95) in &per1 {
        println!(
            "  {role}: {:.1} kB/s, frame age p50 {p50:.1} ms, p95 {p95:.1} ms",
            bps / 1e3
        );
    }
    let mut pages = vec![driver];
    for url in ["/", "/experimenter", "/experimenter"] {
        pages.push(b.open(&format!("{}{url}", rig.base), 1280, 720));
    }
    b.activate(&pages[0]);
    let (cpu4, per4) = measure(&rig, &mut b, 10);
    println!("4 pages (2 driver, 2 experimenter; one in the foreground): hsc-view CPU {cpu4:.1} %");
    for (role, bps, p50, p95) in &per4 {
        println!(
            "  {role}: {:.1} kB/s, frame age p50 {p50:.1} ms, p95 {p95:.1} ms",
            bps / 1e3
        );
    }
    b.activate(&pages[2]);
    let (_, per_e) = measure(&rig, &mut b, 10);
    for (role, bps, p50, p95) in per_e.iter().filter(|p| p.0 == "experimenter") {
        println!(
            "  (experimenter in the foreground) {role}: {:.1} kB/s, frame age p50 {p50:.1} ms, p95 {p95:.1} ms",
            bps / 1e3
        );
    }
}
