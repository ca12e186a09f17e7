//! A small Chrome DevTools Protocol client over a WebSocket (tungstenite, blocking): Debian's
//! headless chromium, one page per [`Page`], console errors and exceptions collected.

use std::io::{BufRead, BufReader};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{Value, json};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

/// The browser binary: `HSC_CHROMIUM`, else Debian's `/usr/bin/chromium`. Missing is a
/// failure, never a skip.
pub fn chromium() -> PathBuf {
    let p = std::env::var_os("HSC_CHROMIUM")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium"));
    assert!(
        p.is_file(),
        "{} is missing: the browser tests need Debian's chromium \
         (`apt-get install chromium`; scripts/test installs it)",
        p.display()
    );
    p
}

/// A headless chromium, killed when dropped.
pub struct Browser {
    child: Child,
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    next_id: u64,
    _profile: tempfile::TempDir,
    /// Console errors and exceptions, per session.
    pub errors: Vec<(String, String)>,
    events: Vec<Value>,
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// One tab.
pub struct Page {
    pub session: String,
    pub target: String,
}

impl Browser {
    pub fn launch() -> Self {
        let profile = tempfile::tempdir().expect("profile dir");
        let mut child = Command::new(chromium())
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--no-default-browser-check",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--disable-extensions",
                "--disable-default-apps",
                "--disable-dev-shm-usage",
                "--mute-audio",
                "--password-store=basic",
                "--use-mock-keychain",
                "--remote-debugging-address=127.0.0.1",
                "--remote-debugging-port=0",
                "--window-size=960,540",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .arg("about:blank")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .expect("starting chromium");
        let stderr = child.stderr.take().expect("chromium stderr");
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            let mut sent = false;
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if sent {
                    continue;
                }
                if let Some(i) = line.find("ws://") {
                    let _ = tx.send(line[i..].trim().to_string());
                    sent = true;
                }
            }
        });
        let url = rx
            .recv_timeout(Duration::from_secs(30))
            .expect("chromium printed no DevTools URL within 30 s");
        assert!(url.starts_with("ws://127.0.0.1:"), "{url}");
        let (ws, _) = tungstenite::connect(url.as_str()).expect("DevTools WebSocket");
        if let MaybeTlsStream::Plain(s) = ws.get_ref() {
            let _ = s.set_read_timeout(Some(Duration::from_millis(200)));
        }
        Self {
            child,
            ws,
            next_id: 1,
            _profile: profile,
            errors: Vec::new(),
            events: Vec::new(),
        }
    }

    fn note_event(&mut self, v: &Value) {
        let session = v["sessionId"].as_str().unwrap_or("").to_string();
        match v["method"].as_str() {
            Some("Runtime.consoleAPICalled") if v["params"]["type"] == "error" => {
                let text = v["params"]["args"].to_string();
                self.errors.push((session, format!("console.error {text}")));
            }
            Some("Runtime.exceptionThrown") => {
                let d = &v["params"]["exceptionDetails"];
                self.errors.push((session, format!("exception {d}")));
            }
            Some("Log.entryAdded") if v["params"]["entry"]["level"] == "error" => {
                let e = &v["params"]["entry"];
                self.errors.push((session, format!("log {e}")));
            }
            _ => {}
        }
        self.events.push(v.clone());
        if self.events.len() > 1000 {
            self.events.drain(..500);
        }
    }

    /// Sends a command and waits for its result.
    pub fn call(&mut self, session: Option<&str>, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let mut msg = json!({ "id": id, "method": method, "params": params });
        if let Some(s) = session {
            msg["sessionId"] = json!(s);
        }
        self.ws
            .send(Message::text(msg.to_string()))
            .expect("DevTools send");
        let end = Instant::now() + Duration::from_secs(30);
        while Instant::now() < end {
            let m = match self.ws.read() {
                Ok(m) => m,
                Err(tungstenite::Error::Io(e))
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    continue;
                }
                Err(e) => panic!("DevTools connection: {e}"),
            };
            let Message::Text(t) = m else { continue };
            let v: Value = serde_json::from_str(t.as_str()).expect("DevTools JSON");
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {}", v["error"]);
                return v["result"].clone();
            }
            self.note_event(&v);
        }
        panic!("{method}: no answer in 30 s");
    }

    /// Takes in pending events for `d`.
    pub fn pump(&mut self, d: Duration) {
        let end = Instant::now() + d;
        while Instant::now() < end {
            match self.ws.read() {
                Ok(Message::Text(t)) => {
                    if let Ok(v) = serde_json::from_str::<Value>(t.as_str()) {
                        self.note_event(&v);
                    }
                }
                Ok(_) => {}
                Err(_) => {}
            }
        }
    }

    /// A new tab of `width`×`height` CSS pixels at `url`, loaded.
    pub fn open(&mut self, url: &str, width: u32, height: u32) -> Page {
        let t = self.call(None, "Target.createTarget", json!({ "url": "about:blank" }));
        let target = t["targetId"].as_str().expect("targetId").to_string();
        let a = self.call(
            None,
            "Target.attachToTarget",
            json!({ "targetId": target, "flatten": true }),
        );
        let session = a["sessionId"].as_str().expect("sessionId").to_string();
        let s = Some(session.as_str());
        self.call(s, "Runtime.enable", json!({}));
        self.call(s, "Log.enable", json!({}));
        self.call(s, "Page.enable", json!({}));
        self.call(
            s,
            "Emulation.setDeviceMetricsOverride",
            json!({ "width": width, "height": height, "deviceScaleFactor": 1, "mobile": false }),
        );
        let page = Page { session, target };
        self.navigate(&page, url);
        page
    }

    pub fn navigate(&mut self, page: &Page, url: &str) {
        self.call(Some(&page.session), "Page.navigate", json!({ "url": url }));
        let ok = self.wait(
            page,
            Duration::from_secs(20),
            "document.readyState === 'complete'",
        );
        assert!(ok, "{url} did not load");
    }

    /// Evaluates `expr` in the page (promises awaited) and returns its value.
    pub fn eval(&mut self, page: &Page, expr: &str) -> Value {
        let r = self.call(
            Some(&page.session),
            "Runtime.evaluate",
            json!({ "expression": expr, "returnByValue": true, "awaitPromise": true }),
        );
        assert!(
            r.get("exceptionDetails").is_none(),
            "{expr}: {}",
            r["exceptionDetails"]
        );
        r["result"]["value"].clone()
    }

    /// Polls `expr` until it is true or `timeout` passes.
    pub fn wait(&mut self, page: &Page, timeout: Duration, expr: &str) -> bool {
        let end = Instant::now() + timeout;
        while Instant::now() < end {
            if self.eval(page, expr) == json!(true) {
                return true;
            }
            self.pump(Duration::from_millis(100));
        }
        false
    }

    /// A screenshot of the tab: PNG bytes and the decoded RGBA image.
    pub fn screenshot(&mut self, page: &Page) -> (Vec<u8>, Image) {
        self.activate(page);
        let r = self.call(
            Some(&page.session),
            "Page.captureScreenshot",
            json!({ "format": "png" }),
        );
        let png = base64(r["data"].as_str().expect("screenshot data"));
        let img = Image::decode(&png);
        (png, img)
    }

    /// Brings the tab to the front (a background tab does not paint).
    pub fn activate(&mut self, page: &Page) {
        self.call(
            None,
            "Target.activateTarget",
            json!({ "targetId": page.target }),
        );
        self.pump(Duration::from_millis(300));
    }

    /// Errors seen on `page` so far.
    pub fn errors_of(&self, page: &Page) -> Vec<String> {
        self.errors
            .iter()
            .filter(|(s, _)| *s == page.session)
            .map(|(_, e)| e.clone())
            .collect()
    }

    /// A real mouse click at CSS pixel (x, y).
    pub fn click(&mut self, page: &Page, x: f64, y: f64) {
        for kind in ["mousePressed", "mouseReleased"] {
            self.call(
                Some(&page.session),
                "Input.dispatchMouseEvent",
                json!({ "type": kind, "x": x, "y": y, "button": "left", "clickCount": 1 }),
            );
        }
    }

    /// Freezes (`"frozen"`) or resumes (`"active"`) the tab, as a browser does a background tab.
    pub fn lifecycle(&mut self, page: &Page, state: &str) {
        self.call(
            Some(&page.session),
            "Page.setWebLifecycleState",
            json!({ "state": state }),
        );
    }
}

/// An RGBA image.
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgba: Vec<u8>,
}

impl Image {
    pub fn decode(png_bytes: &[u8]) -> Self {
        let mut dec = png::Decoder::new(std::io::Cursor::new(png_bytes));
        dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = dec.read_info().expect("png header");
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).expect("png frame");
        let (w, h) = (info.width as usize, info.height as usize);
        let rgba = match info.color_type {
            png::ColorType::Rgba => buf[..w * h * 4].to_vec(),
            png::ColorType::Rgb => buf[..w * h * 3]
                .chunks(3)
                .flat_map(|p| [p[0], p[1], p[2], 255])
                .collect(),
            other => panic!("unexpected PNG colour type {other:?}"),
        };
        Self {
            width: w,
            height: h,
            rgba,
        }
    }

    pub fn px(&self, x: usize, y: usize) -> [u8; 3] {
        let i = (y * self.width + x) * 4;
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2]]
    }
}

/// Standard base64 (the screenshot's encoding).
pub fn base64(s: &str) -> Vec<u8> {
    let val = |c: u8| match c {
        b'A'..=b'Z' => Some(c - b'A'),
        b'a'..=b'z' => Some(c - b'a' + 26),
        b'0'..=b'9' => Some(c - b'0' + 52),
        b'+' => Some(62),
        b'/' => Some(63),
        _ => None,
    };
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes().filter_map(val) {
        acc = (acc << 6) | u32::from(c);
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    out
}
