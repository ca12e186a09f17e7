//! Bad requests and slow pages against a live rig.

use std::io::Write;
use std::net::TcpStream;
use std::time::{Duration, Instant};

use tungstenite::Message;

use crate::cdp::Browser;
use crate::pages::straight_scenario;
use crate::support::{Bus, Rig, http, http_bytes, require_netns, serial};

const TOKEN: &str = "hardening-token-0123456789";

fn warn_lines(rig: &Rig) -> usize {
    rig.log("hsc-view.log")
        .lines()
        .filter(|l| l.contains("WARN"))
        .count()
}

#[test]
fn malformed_oversized_and_unauthenticated_requests_get_a_4xx_and_a_log_line() {
    let _g = serial();
    require_netns();
    let tmp = tempfile::tempdir().expect("tmp");
    let scn = straight_scenario(tmp.path());
    let mut rig = Rig::start(17863, &scn, &["--token", TOKEN]);
    let p = rig.port;
    // hsc-view takes in what the bus carries: compared with this test's own subscriber over
    // the same window (the machine's load moves the publisher's rate, not the comparison).
    let mut bus = Bus::new(&rig.url);
    let (seen, took) = rig.vehicle_intake(&mut bus, 200);
    assert!(
        seen >= 200.0 && took >= 0.95 * seen,
        "before: hsc-view took in {took} vehicle states while the bus carried {seen}"
    );
    let host = format!("Host: 127.0.0.1:{p}\r\n");
    let big_header = format!(
        "GET / HTTP/1.1\r\n{host}X-Big: {}\r\n\r\n",
        "a".repeat(20_000)
    );
    let long_uri = format!("GET /{} HTTP/1.1\r\n{host}\r\n", "a".repeat(3000));
    let estop = |headers: &str, body: &str| {
        format!(
            "POST /api/estop HTTP/1.1\r\n{host}Connection: close\r\nContent-Length: {}\r\n{headers}\r\n{body}",
            body.len()
        )
    };
    let auth = format!("Authorization: Bearer {TOKEN}\r\n");
    let json = "Content-Type: application/json\r\n";
    let ws = |q: &str| {
        format!(
            "GET /ws{q} HTTP/1.1\r\n{host}Connection: Upgrade\r\nUpgrade: websocket\r\n\
             Sec-WebSocket-Version: 13\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
        )
    };
    let cases: Vec<(&str, Vec<u8>, u16)> = vec![
        ("garbage", b"GARBAGE\r\n\r\n".to_vec(), 400),
        (
            "binary junk",
            vec![0xff, 0x00, 0xfe, b'\r', b'\n', b'\r', b'\n'],
            400,
        ),
        ("header too large", big_header.into_bytes(), 431),
        ("URI too long", long_uri.into_bytes(), 414),
        (
            "unknown page",
            format!("GET /etc/passwd HTTP/1.1\r\n{host}\r\n").into_bytes(),
            404,
        ),
        (
            "wrong method",
            format!("DELETE /api/estop HTTP/1.1\r\n{host}\r\n").into_bytes(),
            405,
        ),
        (
            "POST a page",
            format!("POST / HTTP/1.1\r\n{host}Content-Length: 0\r\n\r\n").into_bytes(),
            405,
        ),
        (
            "foreign Host",
            b"GET / HTTP/1.1\r\nHost: evil.example\r\n\r\n".to_vec(),
            400,
        ),
        ("no token", estop(json, "{}").into_bytes(), 401),
        (
            "wrong token",
            estop(
                &format!("{json}Authorization: Bearer nope-nope-nope-nope\r\n"),
                "{}",
            )
            .into_bytes(),
            401,
        ),
        (
            "not JSON",
            estop(&format!("{auth}Content-Type: text/plain\r\n"), "stop").into_bytes(),
            415,
        ),
        (
            "body too large",
            estop(&format!("{auth}{json}"), &"x".repeat(5000)).into_bytes(),
            413,
        ),
        (
            "malformed JSON",
            estop(&format!("{auth}{json}"), "{\"reason\":").into_bytes(),
            400,
        ),
        (
            "unknown field",
            estop(&format!("{auth}{json}"), "{\"arm\":true}").into_bytes(),
            400,
        ),
        (
            "cross-origin",
            estop(
                &format!("{auth}{json}Origin: http://evil.example\r\n"),
                "{}",
            )
            .into_bytes(),
            403,
        ),
        ("WebSocket without role", ws("").into_bytes(), 400),
        (
            "WebSocket with a bad role",
            ws("?role=root").into_bytes(),
            400,
        ),
        (
            "not a WebSocket",
            format!("GET /ws?role=driver HTTP/1.1\r\n{host}\r\n").into_bytes(),
            400,
        ),
    ];
    for (what, req, want) in &cases {
        let n = warn_lines(&rig);
        let a = http_bytes(p, req);
        assert_eq!(a.status, *want, "{what}: {a:?}");
        let t0 = Instant::now();
        while warn_lines(&rig) == n && t0.elapsed() < Duration::from_secs(10) {
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(
            warn_lines(&rig) > n,
            "{what}: no log line\n{}",
            rig.log("hsc-view.log")
        );
    }
    // A page that sends junk or too much over its WebSocket: logged, dropped, nothing else.
    let (mut sock, _) =
        tungstenite::connect(format!("ws://127.0.0.1:{p}/ws?role=driver")).expect("ws");
    let n = warn_lines(&rig);
    sock.send(Message::text("{not json")).expect("send");
    sock.send(Message::text("x".repeat(8192))).expect("send");
    let t0 = Instant::now();
    while warn_lines(&rig) < n + 2 && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    let log = rig.log("hsc-view.log");
    assert!(log.contains("malformed message from a page"), "{log}");
    assert!(log.contains("WebSocket failed"), "{log}");
    drop(sock);

    // A flood of bad requests: the bus side keeps its rate, hsc-view stays up.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let flood = {
        let stop = std::sync::Arc::clone(&stop);
        std::thread::spawn(move || {
            let mut n = 0u64;
            while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                if let Ok(mut s) = TcpStream::connect(("127.0.0.1", p)) {
                    let _ = s.write_all(b"GARBAGE /\x01\x02 HTTP/9\r\n\r\n");
                    n += 1;
                }
            }
            n
        })
    };
    // 300 vehicle states (3 s at 100 Hz, longer on a loaded machine) under the flood.
    let (seen, took) = rig.vehicle_intake(&mut bus, 300);
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let flooded = flood.join().unwrap_or(0);
    assert!(flooded > 50, "{flooded} bad requests sent");
    assert!(
        seen >= 300.0,
        "{seen} vehicle states on the bus in 60 s of flood"
    );
    assert!(
        took >= 0.95 * seen,
        "hsc-view took in {took} vehicle states while the bus carried {seen}"
    );
    let stats = rig.stats();
    assert_eq!(stats["bus_dropped"], 0, "{stats}");
    assert_eq!(stats["estops"], 0, "no request E-stopped: {stats}");
    let ok = http(
        p,
        &format!("GET / HTTP/1.1\r\n{host}Connection: close\r\n\r\n"),
    );
    assert_eq!(ok.status, 200);
    assert!(matches!(rig.view.0.try_wait(), Ok(None)), "hsc-view exited");
    assert!(!rig.log("hsc-view.log").contains("panicked"));
}

#[test]
fn a_stalled_client_and_a_frozen_tab_do_not_make_hsc_view_buffer() {
    let _g = serial();
    require_netns();
    let tmp = tempfile::tempdir().expect("tmp");
    let scn = straight_scenario(tmp.path());
    let rig = Rig::start(17864, &scn, &["--stall-timeout-s", "3"]);
    let p = rig.port;
    let mut b = Browser::launch();
    let live = b.open(&format!("{}/experimenter", rig.base), 1280, 720);
    let frozen = b.open(&format!("{}/", rig.base), 960, 540);
    let ds = "document.body.dataset";
    for page in [&live, &frozen] {
        b.activate(page);
        assert!(b.wait(
            page,
            Duration::from_secs(40),
            &format!("{ds}.ws === 'open' && +{ds}.frames > 10")
        ));
    }
    let rss0 = rig.stats()["rss_kb"].as_f64().unwrap_or(0.0);
    // A client that completes the handshake and then reads nothing.
    let mut stalled = TcpStream::connect(("127.0.0.1", p)).expect("connect");
    stalled
        .write_all(
            format!(
                "GET /ws?role=experimenter HTTP/1.1\r\nHost: 127.0.0.1:{p}\r\nConnection: Upgrade\r\n\
                 Upgrade: websocket\r\nSec-WebSocket-Version: 13\r\n\
                 Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n\r\n"
            )
            .as_bytes(),
        )
        .expect("handshake");
    b.lifecycle(&frozen, "frozen");
    let clients = |rig: &Rig| {
        rig.stats()["clients"]
            .as_array()
            .cloned()
            .unwrap_or_default()
    };
    let t0 = Instant::now();
    while clients(&rig).len() < 3 && t0.elapsed() < Duration::from_secs(20) {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(clients(&rig).len(), 3, "{:?}", clients(&rig));
    let live_frames = |rig: &Rig| {
        clients(rig)
            .iter()
            .filter(|c| c["role"] == "experimenter")
            .map(|c| c["frames"].as_u64().unwrap_or(0))
            .max()
            .unwrap_or(0)
    };
    // hsc-view keeps at most one frame per page whatever the page does (on loopback the
    // kernel and chromium's network process absorb megabytes before a send would block; a send
    // that does block past --stall-timeout-s drops the page). The bus side and the live page
    // go on.
    let mut bus = Bus::new(&rig.url);
    let (seen, took) = rig.vehicle_intake(&mut bus, 300);
    assert!(
        seen >= 300.0 && took >= 0.95 * seen,
        "with a stalled client hsc-view took in {took} vehicle states while the bus carried {seen}"
    );
    // 10 s of watching, and on until the live page has reported 300 more frames (10 s at
    // 30 Hz; a loaded machine paints slower: 120 s bounds a failure, not the speed).
    let f0 = live_frames(&rig);
    let t0 = Instant::now();
    let mut max_pending = 0u64;
    while t0.elapsed() < Duration::from_secs(10)
        || (live_frames(&rig) <= f0 + 300 && t0.elapsed() < Duration::from_secs(120))
    {
        for c in clients(&rig) {
            max_pending = max_pending.max(c["pending_bytes"].as_u64().unwrap_or(0));
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(
        max_pending < 64 * 1024,
        "one frame pending at most: {max_pending} bytes"
    );
    assert!(
        live_frames(&rig) > f0 + 300,
        "the live page's frames stopped: {} in {:.0} s",
        live_frames(&rig) - f0,
        t0.elapsed().as_secs_f64()
    );
    let rss1 = rig.stats()["rss_kb"].as_f64().unwrap_or(0.0);
    assert!(
        rss1 - rss0 < 16.0 * 1024.0,
        "hsc-view grew from {rss0} to {rss1} KiB"
    );
    let (seen, took) = rig.vehicle_intake(&mut bus, 200);
    assert!(
        seen >= 200.0 && took >= 0.95 * seen,
        "after: hsc-view took in {took} vehicle states while the bus carried {seen}"
    );
    // A new page after all this connects and paints (headless chromium does not restart a
    // frozen tab's animation frames, so the frozen one is not asked to).
    let again = b.open(&format!("{}/", rig.base), 960, 540);
    b.activate(&again);
    assert!(
        b.wait(
            &again,
            Duration::from_secs(40),
            &format!("+{ds}.frames > 30 && {ds}.ws === 'open'")
        ),
        "a new page did not paint"
    );
    drop(stalled);
}
