//! Both pages in headless chromium against a live rig.

use std::path::Path;
use std::time::Duration;

use hsc_lcmtypes::hsc::{status_t, trial_cmd_t};
use serde_json::Value;

use crate::cdp::{Browser, Image};
use crate::support::{Bus, Rig, estop_request, require_netns, root, save_screenshot, serial};

/// A long straight, two lanes; the participant on the right lane's centre from s = 300 m,
/// then 1 m to its left from s = 430 m; an obstacle in the left lane at 380 m.
const STRAIGHT: &str = r#"
name = "view-straight"
description = "a long straight: the participant on the lane centre, then 1 m to the left"
duration_s = 300.0
[track]
lanes = { count = 2, width_m = 3.5 }
[[track.segment]]
straight = { length_m = 4000.0 }
[speed]
constant_m_s = 10.0
[automation]
lane = 0
[human]
lane = 0
[[human.offset]]
s_m = 400.0
length_m = 30.0
offset_m = 1.0
[participant]
noise_rad = 0.0
[start]
s_m = 300.0
[[obstacle]]
s_m = 380.0
lateral_m = 1.75
length_m = 4.0
width_m = 2.0
seen_by = "both"
"#;

pub fn straight_scenario(dir: &Path) -> std::path::PathBuf {
    let p = dir.join("straight.toml");
    std::fs::write(&p, STRAIGHT).expect("scenario");
    p
}

fn num(v: &Value) -> f64 {
    match v {
        Value::String(s) => s.parse().unwrap_or(f64::NAN),
        Value::Number(n) => n.as_f64().unwrap_or(f64::NAN),
        _ => f64::NAN,
    }
}

/// Lane-marking pixels: bright and grey (the markings are #f2f2f2 on #4d4f52 asphalt).
fn is_marking(p: [u8; 3]) -> bool {
    let (lo, hi) = (
        p.iter().min().copied().unwrap_or(0),
        p.iter().max().copied().unwrap_or(0),
    );
    lo > 190 && hi - lo < 30
}

fn is_obstacle(p: [u8; 3]) -> bool {
    p[0] > 200 && (70..=170).contains(&p[1]) && p[2] < 70
}

/// On each row below the horizon, the centres of the nearest marking left and right of the
/// screen's centre, as offsets from the centre (px; left negative). Rows where the nearest
/// left marking is more than `max_ratio` times as far as the right one are left out: there the
/// dashed divider has a gap and the far road edge was found instead.
fn markings_around_centre(img: &Image, max_ratio: f64) -> Vec<(usize, f64, f64)> {
    let cx = img.width as f64 / 2.0;
    let mut rows = Vec::new();
    for y in img.height * 55 / 100..img.height - 4 {
        let mut runs: Vec<(usize, usize)> = Vec::new();
        let mut start = None;
        for x in 0..img.width {
            match (is_marking(img.px(x, y)), start) {
                (true, None) => start = Some(x),
                (false, Some(s)) => {
                    runs.push((s, x - 1));
                    start = None;
                }
                _ => {}
            }
        }
        // A run cut by the image's border has no centre.
        runs.retain(|&(a, _)| a > 0);
        let centres: Vec<f64> = runs
            .iter()
            .map(|&(a, b)| (a + b) as f64 / 2.0 + 0.5 - cx)
            .collect();
        let left = centres
            .iter()
            .copied()
            .filter(|c| *c < 0.0)
            .fold(f64::NEG_INFINITY, f64::max);
        let right = centres
            .iter()
            .copied()
            .filter(|c| *c > 0.0)
            .fold(f64::INFINITY, f64::min);
        if left.is_finite() && right.is_finite() && -left < max_ratio * right {
            rows.push((y, left, right));
        }
    }
    rows
}

fn count(img: &Image, f: impl Fn([u8; 3]) -> bool) -> usize {
    (0..img.height)
        .flat_map(|y| (0..img.width).map(move |x| (x, y)))
        .filter(|&(x, y)| f(img.px(x, y)))
        .count()
}

#[test]
fn driver_view_markings_follow_the_vehicle_and_obstacles_are_drawn() {
    let _g = serial();
    require_netns();
    let tmp = tempfile::tempdir().expect("tmp");
    let scn = straight_scenario(tmp.path());
    let rig = Rig::start(17861, &scn, &[]);
    let mut bus = Bus::new(&rig.url);
    let mut b = Browser::launch();
    let page = b.open(&format!("{}/", rig.base), 960, 540);
    let ds = "document.body.dataset";
    assert!(
        b.wait(
            &page,
            Duration::from_secs(20),
            &format!("{ds}.ws === 'open' && +{ds}.frames > 0 && {ds}.u !== undefined")
        ),
        "the driver's page did not connect and paint a vehicle state\n{}",
        rig.logs()
    );
    // Then a trial (the page is up first, so nothing races the machine's load): hscd renders
    // the simulated participant's hands, the world starts again at s = 300 m.
    bus.pump(Duration::from_millis(300));
    bus.command(trial_cmd_t::CMD_ARM, 1, "P01");
    bus.command(trial_cmd_t::CMD_START_TRIAL, 1, "P01");

    // On the lane centre (y = −1.75 on this eastward straight): symmetric markings.
    assert!(
        b.wait(
            &page,
            Duration::from_secs(40),
            &format!("+{ds}.s > 303 && +{ds}.s < 365 && Math.abs(+{ds}.y + 1.75) < 0.03")
        ),
        "the vehicle was not on the lane centre: s {} y {}",
        b.eval(&page, &format!("{ds}.s")),
        b.eval(&page, &format!("{ds}.y"))
    );
    let (png, img) = b.screenshot(&page);
    save_screenshot("hsc-view-driver-centre.png", &png, false);
    assert_eq!((img.width, img.height), (960, 540));
    let rows = markings_around_centre(&img, 2.0);
    assert!(
        rows.len() >= 8,
        "markings found on {} rows: {rows:?}",
        rows.len()
    );
    // Per row within 4 px or 4 % of the lane's width on screen (a dash's slanted end, the
    // heading's last milliradians), and 2 px on average.
    for &(y, l, r) in &rows {
        assert!(
            (l + r).abs() <= 4.0_f64.max(0.04 * (r - l)),
            "row {y}: markings at {l:+.1} and {r:+.1} px from the centre are not symmetric"
        );
    }
    let asym = rows.iter().map(|&(_, l, r)| (l + r).abs()).sum::<f64>() / rows.len() as f64;
    assert!(asym <= 2.0, "mean asymmetry {asym:.2} px: {rows:?}");
    let centred: f64 = rows.iter().map(|&(_, l, r)| (l + r) / 2.0).sum::<f64>() / rows.len() as f64;
    // The obstacle ahead (20-80 m) is drawn.
    let orange = count(&img, is_obstacle);
    assert!(orange > 100, "{orange} obstacle pixels");
    assert!(num(&b.eval(&page, &format!("{ds}.obstaclesDrawn"))) >= 1.0);

    // 1 m left of the lane centre (y = −0.75): the markings move right.
    assert!(
        b.wait(
            &page,
            Duration::from_secs(40),
            &format!("+{ds}.s > 440 && Math.abs(+{ds}.y + 0.75) < 0.03")
        ),
        "the vehicle did not move 1 m left: s {} y {}",
        b.eval(&page, &format!("{ds}.s")),
        b.eval(&page, &format!("{ds}.y"))
    );
    // The page's state has moved; the compositor's picture can lag it by a frame or two on a
    // loaded machine, so look again (a few times, 300 ms apart) before judging the pixels.
    let mut attempt = 0;
    let (png, rows) = loop {
        let (png, img) = b.screenshot(&page);
        let rows = markings_around_centre(&img, 1.0);
        attempt += 1;
        let moved = rows.len() >= 8 && rows.iter().all(|&(_, l, r)| (l + r) / 2.0 > 3.0);
        if moved || attempt >= 5 {
            break (png, rows);
        }
        std::thread::sleep(Duration::from_millis(300));
    };
    save_screenshot("hsc-view-driver-offset.png", &png, false);
    assert!(rows.len() >= 8, "markings found on {} rows", rows.len());
    for &(y, l, r) in &rows {
        assert!(
            (l + r) / 2.0 > 3.0,
            "row {y}: the lane's markings ({l:+.1}, {r:+.1} px) did not move right"
        );
    }
    let shifted: f64 = rows.iter().map(|&(_, l, r)| (l + r) / 2.0).sum::<f64>() / rows.len() as f64;
    assert!(
        shifted > centred + 20.0,
        "mean lane centre {centred:.1} → {shifted:.1} px"
    );
    // The page keeps rendering.
    let f0 = num(&b.eval(&page, &format!("{ds}.frames")));
    b.pump(Duration::from_secs(3));
    let f1 = num(&b.eval(&page, &format!("{ds}.frames")));
    assert!(f1 - f0 >= 30.0, "{} frames in 3 s", f1 - f0);
    assert_eq!(b.errors_of(&page), Vec::<String>::new(), "console errors");
    assert!(
        rig.log("hsc-view.log")
            .lines()
            .all(|l| !l.contains("panicked"))
    );
}

const TOKEN: &str = "view-test-token-0123456789";

#[test]
fn experimenter_view_places_the_vehicle_and_estop_needs_the_token() {
    let _g = serial();
    require_netns();
    let scn = root().join("drive/examples/scenarios/obstacle-human.toml");
    let rig = Rig::start(17862, &scn, &["--token", TOKEN]);
    let mut bus = Bus::new(&rig.url);
    let mut b = Browser::launch();
    // Both pages first, then the trial (the world starts at s = 0 on it), so the driver's
    // screenshot below does not race the machine's load.
    let exp = b.open(&format!("{}/experimenter", rig.base), 1280, 720);
    let drv = b.open(&format!("{}/", rig.base), 960, 540);
    b.activate(&exp);
    let ds = "document.body.dataset";
    let map = "document.getElementById('map').dataset";
    assert!(
        b.wait(
            &exp,
            Duration::from_secs(20),
            &format!("{ds}.ws === 'open' && +{ds}.frames > 0 && {map}.vx !== undefined")
        ),
        "the experimenter's page did not connect and draw the vehicle\n{}",
        rig.logs()
    );
    bus.pump(Duration::from_millis(300));
    bus.command(trial_cmd_t::CMD_ARM, 1, "P07");
    bus.command(trial_cmd_t::CMD_START_TRIAL, 1, "P07");
    let f0 = num(&b.eval(&exp, &format!("{ds}.frames")));
    b.pump(Duration::from_secs(3));
    let f1 = num(&b.eval(&exp, &format!("{ds}.frames")));
    assert!(f1 - f0 >= 30.0, "{} frames in 3 s", f1 - f0);

    // The trial, from the events (and the accepted start command).
    assert!(
        b.wait(
            &exp,
            Duration::from_secs(5),
            "document.getElementById('trial').textContent.includes('P07')"
        ),
        "{}",
        b.eval(&exp, "document.getElementById('trial').textContent")
    );
    let trial = b
        .eval(&exp, "document.getElementById('trial').textContent")
        .to_string();
    assert!(
        trial.contains("adaptive") && trial.contains("trial 1"),
        "{trial}"
    );

    // The driver's screen beside it, when the obstacle (s = 290 m) is ahead.
    b.activate(&drv);
    assert!(
        b.wait(
            &drv,
            Duration::from_secs(30),
            &format!("+{ds}.s > 200 && +{ds}.s < 270")
        ),
        "the driver's page: s = {}",
        b.eval(&drv, &format!("{ds}.s"))
    );
    let (png, img) = b.screenshot(&drv);
    save_screenshot("hsc-view-driver.png", &png, true);
    assert!(count(&img, is_obstacle) > 50, "the obstacle ahead is drawn");

    // The map puts the vehicle where HSC_VEHICLE_STATE says.
    let (png, img) = b.screenshot(&exp);
    const MAP_JS: &str = "(() => { const m = document.getElementById('map'); \
        const r = m.getBoundingClientRect(); const d = m.dataset; \
        const w = hscMap.worldToCss(+d.vx, +d.vy); \
        return { vx: +d.vx, vy: +d.vy, vu: +d.vu, px: +d.px, py: +d.py, wx: w[0], wy: w[1], \
        left: r.left, top: r.top }; })()";
    let at = b.eval(&exp, MAP_JS);
    save_screenshot("hsc-view-experimenter.png", &png, true);
    bus.pump(Duration::from_millis(300));
    let vu = at["vu"].as_f64().unwrap_or(0.0) as i64;
    let v = bus
        .vehicles
        .iter()
        .find(|v| v.utime == vu)
        .unwrap_or_else(|| panic!("no HSC_VEHICLE_STATE with utime {vu} on the bus"));
    let (vx, vy) = (
        at["vx"].as_f64().unwrap_or(f64::NAN),
        at["vy"].as_f64().unwrap_or(f64::NAN),
    );
    assert!(
        (vx - v.x_m).abs() < 1e-3 && (vy - v.y_m).abs() < 1e-3,
        "page ({vx}, {vy}) vs bus ({}, {})",
        v.x_m,
        v.y_m
    );
    let (px, py) = (
        at["px"].as_f64().unwrap_or(f64::NAN),
        at["py"].as_f64().unwrap_or(f64::NAN),
    );
    assert!(
        (px - at["wx"].as_f64().unwrap_or(0.0)).abs() < 0.01
            && (py - at["wy"].as_f64().unwrap_or(0.0)).abs() < 0.01,
        "{at}"
    );
    let (sx, sy) = (
        at["left"].as_f64().unwrap_or(0.0) + px,
        at["top"].as_f64().unwrap_or(0.0) + py,
    );
    let magenta = |p: [u8; 3]| p[0] > 200 && p[1] < 90 && p[2] > 150;
    let near = (-6i64..=6)
        .flat_map(|dy| (-6i64..=6).map(move |dx| (dx, dy)))
        .filter(|&(dx, dy)| {
            let (x, y) = ((sx as i64 + dx) as usize, (sy as i64 + dy) as usize);
            x < img.width && y < img.height && magenta(img.px(x, y))
        })
        .count();
    assert!(
        near >= 10,
        "{near} vehicle pixels around ({sx:.0}, {sy:.0})"
    );
    assert_eq!(
        b.errors_of(&exp),
        Vec::<String>::new(),
        "experimenter console errors"
    );
    assert_eq!(
        b.errors_of(&drv),
        Vec::<String>::new(),
        "driver console errors"
    );

    // E-stop without the token: refused (page and raw), hscd not stopped.
    let button = "(() => { const r = document.getElementById('estop').getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; })()";
    let xy = b.eval(&exp, button);
    b.click(
        &exp,
        xy[0].as_f64().unwrap_or(0.0),
        xy[1].as_f64().unwrap_or(0.0),
    );
    assert!(
        b.wait(
            &exp,
            Duration::from_secs(5),
            &format!("({ds}.estop || '').startsWith('refused 401')")
        ),
        "{}",
        b.eval(&exp, &format!("{ds}.estop"))
    );
    let json = "Content-Type: application/json\r\n";
    let refused = estop_request(rig.port, json, "{}");
    assert_eq!(refused.status, 401);
    assert!(
        refused
            .head
            .to_ascii_lowercase()
            .contains("www-authenticate: bearer"),
        "{refused:?}"
    );
    let wrong = format!(
        "{json}Authorization: Bearer {}x\r\n",
        &TOKEN[..TOKEN.len() - 1]
    );
    assert_eq!(estop_request(rig.port, &wrong, "{}").status, 401);
    bus.pump(Duration::from_millis(500));
    assert_ne!(
        bus.daemon_state(),
        status_t::STATE_ESTOP,
        "refused E-stops stopped hscd"
    );
    assert!(rig.log("hsc-view.log").contains("status=401"));

    // With the token (from the URL's fragment): hscd goes to ESTOP.
    b.navigate(&exp, "about:blank");
    b.navigate(&exp, &format!("{}/experimenter#token={TOKEN}", rig.base));
    assert!(b.wait(
        &exp,
        Duration::from_secs(10),
        &format!("{ds}.ws === 'open'")
    ));
    let xy = b.eval(&exp, button);
    b.click(
        &exp,
        xy[0].as_f64().unwrap_or(0.0),
        xy[1].as_f64().unwrap_or(0.0),
    );
    assert!(
        b.wait(
            &exp,
            Duration::from_secs(5),
            &format!("{ds}.estop === 'sent'")
        ),
        "{}",
        b.eval(&exp, &format!("{ds}.estop"))
    );
    let mut state = -1;
    for _ in 0..30 {
        state = bus.daemon_state();
        if state == status_t::STATE_ESTOP {
            break;
        }
    }
    assert_eq!(
        state,
        status_t::STATE_ESTOP,
        "hscd after the E-stop\n{}",
        rig.logs()
    );
    assert!(
        b.wait(
            &exp,
            Duration::from_secs(5),
            &format!("{ds}.daemonState === 'ESTOP'")
        ),
        "the page shows the daemon's ESTOP"
    );
    let errors: Vec<String> = b
        .errors_of(&exp)
        .into_iter()
        .filter(|e| !e.contains("status of 401"))
        .collect();
    assert_eq!(
        errors,
        Vec::<String>::new(),
        "console errors other than the refused E-stop"
    );
}
