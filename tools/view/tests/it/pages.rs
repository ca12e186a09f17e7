//! Both pages in headless chromium against a live rig.

use std::path::Path;
use std::time::{Duration, Instant};

use hsc_lcmtypes::hsc::{status_t, trial_cmd_t};
use serde_json::Value;

use crate::cdp::{Browser, Image, Page};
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

/// Where driver.js's pinhole camera (60° field of view, the eye 1.2 m up and 1.2 m ahead of
/// the rear axle, the horizon at 45 % of the height) draws the line y = `line_y` of this
/// eastward straight on row `row` of a 960×540 page, from a rear axle at lateral `y` heading
/// `h`: px from the screen's centre, left negative.
fn projected_x(row: usize, y: f64, h: f64, line_y: f64) -> f64 {
    let f = 480.0 / 30.0_f64.to_radians().tan();
    let horizon = (540.0_f64 * 0.45).round();
    let fwd = f * 1.2 / (row as f64 + 0.5 - horizon);
    let (s, c) = h.sin_cos();
    let d = line_y - (y + 1.2 * s);
    let left = -(fwd - d * s) / c * s + d * c;
    -f * left / fwd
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
            Duration::from_secs(40),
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

    // On the lane centre (y = −1.75 on this eastward straight, heading 0): symmetric markings.
    // The page is held on a pose that is there, and the screenshot is of that pose.
    let numbers = format!(
        "({{ s: {ds}.s, y: {ds}.y, h: {ds}.h, u: {ds}.u, obstacles: {ds}.obstaclesDrawn }})"
    );
    let centre = format!(
        "+{ds}.s > 303 && +{ds}.s < 365 && Math.abs(+{ds}.y + 1.75) < 0.03 \
         && Math.abs(+{ds}.h) < 0.003"
    );
    let held = hold_when(
        &mut b,
        &page,
        DRIVER,
        &centre,
        &numbers,
        Duration::from_secs(40),
    )
    .unwrap_or_else(|| {
        panic!(
            "the vehicle was not on the lane centre: {}",
            b.eval(&page, &numbers)
        )
    });
    let (png, img) = held_screenshot(&mut b, &page, DRIVER, &numbers, &held);
    save_screenshot("hsc-view-driver-centre.png", &png, false);
    assert_eq!((img.width, img.height), (960, 540));
    let rows = markings_around_centre(&img, 2.0);
    assert!(
        rows.len() >= 8,
        "markings found on {} rows ({held}): {rows:?}",
        rows.len()
    );
    // Symmetric about where the held pose's residual offset puts the lane's middle (0 px on
    // an idle machine: y = −1.750, h = 0; a loaded one's late ticks leave the vehicle a few
    // cm and milliradians off, i.e. a few px): per row within 4 px or 4 % of the lane's width
    // on screen (a dash's slanted end), and 2 px on average.
    let (py, ph) = (num(&held["y"]), num(&held["h"]));
    let off = |row: usize, l: f64, r: f64| {
        let mid = (projected_x(row, py, ph, 0.0) + projected_x(row, py, ph, -3.5)) / 2.0;
        l + r - 2.0 * mid
    };
    for &(y, l, r) in &rows {
        assert!(
            off(y, l, r).abs() <= 4.0_f64.max(0.04 * (r - l)),
            "row {y}: markings at {l:+.1} and {r:+.1} px from the centre are not symmetric \
             ({held}: {:+.1} px off)",
            off(y, l, r)
        );
    }
    let asym = rows
        .iter()
        .map(|&(y, l, r)| off(y, l, r).abs())
        .sum::<f64>()
        / rows.len() as f64;
    assert!(
        asym <= 2.0,
        "mean asymmetry {asym:.2} px ({held}): {rows:?}"
    );
    let centred: f64 = rows.iter().map(|&(_, l, r)| (l + r) / 2.0).sum::<f64>() / rows.len() as f64;
    // The obstacle ahead (20-80 m) is drawn.
    let orange = count(&img, is_obstacle);
    assert!(orange > 100, "{orange} obstacle pixels ({held})");
    assert!(num(&held["obstacles"]) >= 1.0, "{held}");

    // About 1 m left of the lane centre (y = −0.75): the markings move right. The vehicle
    // stays there to the road's end, weaving ±0.25 m and ±0.08 rad every ~3 s (the simulated
    // participant against the automation's lane keeping), so it is caught heading along the
    // road (|h| < 0.01 rad, at the weave's turning points: 0.45-1.05 m left).
    let left =
        format!("+{ds}.s > 440 && Math.abs(+{ds}.y + 0.75) < 0.3 && Math.abs(+{ds}.h) < 0.01");
    let held = hold_when(
        &mut b,
        &page,
        DRIVER,
        &left,
        &numbers,
        Duration::from_secs(40),
    )
    .unwrap_or_else(|| {
        panic!(
            "the vehicle did not move 1 m left: {}",
            b.eval(&page, &numbers)
        )
    });
    let (png, img) = held_screenshot(&mut b, &page, DRIVER, &numbers, &held);
    let rows = markings_around_centre(&img, 1.0);
    save_screenshot("hsc-view-driver-offset.png", &png, false);
    assert!(
        rows.len() >= 8,
        "markings found on {} rows ({held})",
        rows.len()
    );
    for &(y, l, r) in &rows {
        assert!(
            (l + r) / 2.0 > 3.0,
            "row {y}: the lane's markings ({l:+.1}, {r:+.1} px) did not move right ({held})"
        );
    }
    let shifted: f64 = rows.iter().map(|&(_, l, r)| (l + r) / 2.0).sum::<f64>() / rows.len() as f64;
    assert!(
        shifted > centred + 20.0,
        "mean lane centre {centred:.1} → {shifted:.1} px"
    );
    // The page keeps rendering: 30 more frames (half a second at 60 Hz; the deadline only
    // bounds a failure, a loaded machine paints slower).
    keeps_painting(&mut b, &page);
    assert_eq!(b.errors_of(&page), Vec::<String>::new(), "console errors");
    assert!(
        rig.log("hsc-view.log")
            .lines()
            .all(|l| !l.contains("panicked"))
    );
}

/// The page paints on: 30 more frames than now (half a second at 60 Hz). A count that must
/// be reached, not a rate: the 30 s deadline only bounds a failure (a loaded 2-CPU machine
/// paints headless chromium's frames much slower).
fn keeps_painting(b: &mut Browser, page: &Page) {
    let ds = "document.body.dataset";
    let f0 = num(&b.eval(page, &format!("{ds}.frames")));
    assert!(
        b.wait(
            page,
            Duration::from_secs(30),
            &format!("+{ds}.frames >= {}", f0 + 30.0)
        ),
        "the page painted {} frames in 30 s",
        num(&b.eval(page, &format!("{ds}.frames"))) - f0
    );
}

/// The pages' test hooks: while `hold` is set, the driver's page repeats the pose it drew last
/// and the experimenter's map keeps the vehicle state it has (nothing else uses them).
const DRIVER: &str = "hscDriver";
const MAP: &str = "hscMap";

/// Holds `page` (its test hook `hook.hold`) on the first frame `cond` (a JS expression on the
/// page's numbers) holds on, within `timeout`, and returns the held `numbers` (a JS
/// expression). The condition is checked in the page on every frame, so a state it holds on
/// for a frame or two (the vehicle weaves) is caught however slowly this test's calls come
/// back on a loaded machine; the screenshot [`held_screenshot`] then takes is of exactly
/// that state, however late it comes.
fn hold_when(
    b: &mut Browser,
    page: &Page,
    hook: &str,
    cond: &str,
    numbers: &str,
    timeout: Duration,
) -> Option<Value> {
    let end = Instant::now() + timeout;
    b.activate(page);
    // Resolves within 10 s (the DevTools call's own limit is 30 s); rAF callbacks run in the
    // order they were asked for, so `tick` sees the numbers of the frame just drawn.
    let catch = format!(
        "new Promise((done) => {{ const t0 = performance.now(); const tick = () => {{ \
         if ({cond}) {{ {hook}.hold = true; done(true); }} \
         else if (performance.now() - t0 > 10000) done(false); \
         else requestAnimationFrame(tick); }}; requestAnimationFrame(tick); }})"
    );
    while Instant::now() < end {
        if b.eval(page, &catch) != Value::Bool(true) {
            continue;
        }
        // Two more frames: everything painted from here on is the held state.
        b.eval(
            page,
            "new Promise((r) => requestAnimationFrame(() => requestAnimationFrame(() => r(true))))",
        );
        if b.eval(page, cond) == Value::Bool(true) {
            return Some(b.eval(page, numbers));
        }
        b.eval(page, &format!("{hook}.hold = false"));
    }
    None
}

/// The held page's screenshot; its `numbers` must not have moved meanwhile. Lets go after.
fn held_screenshot(
    b: &mut Browser,
    page: &Page,
    hook: &str,
    numbers: &str,
    held: &Value,
) -> (Vec<u8>, Image) {
    let shot = b.screenshot(page);
    let after = b.eval(page, numbers);
    b.eval(page, &format!("{hook}.hold = false"));
    assert_eq!(held, &after, "the held page moved during its screenshot");
    shot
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
            Duration::from_secs(40),
            &format!("{ds}.ws === 'open' && +{ds}.frames > 0 && {map}.vx !== undefined")
        ),
        "the experimenter's page did not connect and draw the vehicle\n{}",
        rig.logs()
    );
    bus.pump(Duration::from_millis(300));
    bus.command(trial_cmd_t::CMD_ARM, 1, "P07");
    bus.command(trial_cmd_t::CMD_START_TRIAL, 1, "P07");
    keeps_painting(&mut b, &exp);

    // The trial, from the events (and the accepted start command).
    assert!(
        b.wait(
            &exp,
            Duration::from_secs(20),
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

    // The driver's screen beside it, held on a pose with the obstacle (s = 290 m) ahead (at
    // 16 m/s an unheld screenshot a second late could be past it).
    let s_of = format!("({ds}.s)");
    let held = hold_when(
        &mut b,
        &drv,
        DRIVER,
        &format!("+{ds}.s > 200 && +{ds}.s < 270"),
        &s_of,
        Duration::from_secs(40),
    )
    .unwrap_or_else(|| panic!("the driver's page: s = {}", b.eval(&drv, &s_of)));
    let (png, img) = held_screenshot(&mut b, &drv, DRIVER, &s_of, &held);
    save_screenshot("hsc-view-driver.png", &png, true);
    assert!(
        count(&img, is_obstacle) > 50,
        "the obstacle ahead is drawn (s = {held})"
    );

    // The map puts the vehicle where HSC_VEHICLE_STATE says. The vehicle crosses ~12 px of
    // the map a second and a screenshot takes a second on a loaded machine, so the map is held
    // on one vehicle state (the page's test hook) while the numbers and the picture are taken:
    // both are of that state, whatever the load (the numbers read the same before and after).
    const MAP_JS: &str = "(() => { const m = document.getElementById('map'); \
        const r = m.getBoundingClientRect(); const d = m.dataset; \
        const w = hscMap.worldToCss(+d.vx, +d.vy); \
        return { vx: +d.vx, vy: +d.vy, vu: +d.vu, px: +d.px, py: +d.py, wx: w[0], wy: w[1], \
        left: r.left, top: r.top }; })()";
    let at = hold_when(&mut b, &exp, MAP, "true", MAP_JS, Duration::from_secs(10))
        .unwrap_or_else(|| panic!("the map was not held"));
    let (png, img) = held_screenshot(&mut b, &exp, MAP, MAP_JS, &at);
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
            Duration::from_secs(20),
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
        Duration::from_secs(30),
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
            Duration::from_secs(20),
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
            Duration::from_secs(20),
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
