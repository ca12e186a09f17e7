//! `hsc-view` on a socket: the bus thread, the HTTP/1 server (hyper) and the pages' WebSocket
//! tasks (tokio-tungstenite).
//!
//! - The bus thread takes every message of the subscribed channels into the [`Store`] (a
//!   mutex held for microseconds); it never waits for a page.
//! - Each page's task wakes at the display rate, takes a [`Frame`](crate::state::Frame) of
//!   what changed since its [`Cursor`] and sends it. While a send is pending (a slow or
//!   paused page) nothing else is made for that page: the next frame is the newest state
//!   again, so memory per page is one frame whatever the page does. A page whose socket takes
//!   nothing for `--stall-timeout-s` is disconnected.
//! - Every refused request gets a 4xx and a `warn` log line (peer, method, path, status,
//!   why); malformed HTTP is answered by hyper (400, 431) and logged here.

use std::collections::BTreeMap;
use std::convert::Infallible;
use std::net::SocketAddr;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use anyhow::Context;
use futures_util::{SinkExt, StreamExt};
use hsc_lcmtypes::channels::{self, names};
use hsc_lcmtypes::hsc::{
    authority_t, estop_t, event_t, status_t, trial_cmd_t, vehicle_state_t, wheel_state_t,
};
use http_body_util::{BodyExt, Full, Limited};
use hyper::body::{Bytes, Incoming};
use hyper::header::{self, HeaderValue};
use hyper::{Method, Request, Response, StatusCode};
use hyper_util::rt::{TokioIo, TokioTimer};
use lcm::{Lcm, Message, SubscribeOptions};
use serde::{Deserialize, Serialize};
use tokio::net::TcpListener;
use tokio::sync::watch;
use tokio_tungstenite::WebSocketStream;
use tokio_tungstenite::tungstenite::Message as WsMessage;
use tokio_tungstenite::tungstenite::protocol::{Role as WsRole, WebSocketConfig};

use crate::args::Cli;
use crate::assets;
use crate::auth;
use crate::scene::Scene;
use crate::state::{Cursor, Role, Store};

/// The channels read (HSC_TRIAL_CMD only for the participant's name: never acted on).
pub const READ: [&str; 6] = [
    names::VEHICLE_STATE,
    names::WHEEL_STATE,
    names::AUTHORITY,
    names::STATUS,
    names::EVENT,
    names::TRIAL_CMD,
];
/// Longest request target accepted.
pub const MAX_URI: usize = 2048;
/// Largest E-stop request body.
pub const MAX_ESTOP_BODY: usize = 1024;
/// Largest message a page may send (its frame statistics).
pub const MAX_PAGE_MESSAGE: usize = 4096;
/// Most HTTP connections at once (pages, their assets, WebSockets).
pub const MAX_CONNECTIONS: usize = 256;

/// What a page reports about itself once a second.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PageStats {
    /// Frames the page painted since it connected.
    pub frames: u64,
    /// Paint rate over the last report period, frames/s.
    pub fps: f64,
    /// state utime → paint, ms, over the last report period
    pub age_p50_ms: f64,
    /// The same, 95th percentile, ms.
    pub age_p95_ms: f64,
    /// the rendered (interpolated) pose's time → paint, ms
    pub delay_p50_ms: f64,
    /// samples behind the percentiles
    pub n: u64,
    /// The page's tab is hidden (the browser stops painting it).
    pub hidden: bool,
}

#[derive(Debug, Deserialize)]
struct PageMessage {
    t: String,
    #[serde(flatten)]
    stats: PageStats,
}

/// One connected page.
#[derive(Debug, Clone, Serialize)]
pub struct ClientStats {
    /// Connection number, from 1 in connection order.
    pub id: u64,
    /// `driver` or `experimenter`.
    pub role: &'static str,
    /// The peer's address and port.
    pub peer: String,
    /// Time since the WebSocket opened, s.
    pub connected_s: f64,
    /// Frames sent to it.
    pub frames: u64,
    /// Bytes of frames sent to it.
    pub bytes: u64,
    /// Vehicle states superseded before this page's next frame.
    pub skipped: u64,
    /// Sends that took longer than one display period.
    pub slow_sends: u64,
    /// Size of the frame being sent, bytes (0: none pending).
    pub pending_bytes: u64,
    /// What the page last reported about itself (None before its first report).
    pub page: Option<PageStats>,
    #[serde(skip)]
    since: Option<Instant>,
}

/// The settings the handlers need.
#[derive(Debug, Clone)]
pub(crate) struct Config {
    pub bind: SocketAddr,
    pub token: Option<String>,
    pub period: Duration,
    pub driver_authority: bool,
    pub max_clients: usize,
    pub stall_timeout: Duration,
}

/// Shared by every task.
#[derive(Debug)]
pub(crate) struct Ctx {
    pub cfg: Config,
    pub store: Mutex<Store>,
    pub scene_json: Bytes,
    pub lcm: Lcm,
    pub clients: Mutex<BTreeMap<u64, ClientStats>>,
    pub next_client: AtomicU64,
    pub connections: AtomicUsize,
    pub refused: Mutex<BTreeMap<u16, u64>>,
    pub bad_connections: AtomicU64,
    pub bus_dropped: AtomicU64,
    pub estop_seq: AtomicI64,
    pub estops: AtomicU64,
    pub started: Instant,
    pub shutdown: watch::Receiver<bool>,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|p| p.into_inner())
}

type Resp = Response<Full<Bytes>>;

fn respond(status: StatusCode, content_type: &str, body: impl Into<Bytes>) -> Resp {
    let mut r = Response::new(Full::new(body.into()));
    *r.status_mut() = status;
    let h = r.headers_mut();
    if let Ok(v) = HeaderValue::from_str(content_type) {
        h.insert(header::CONTENT_TYPE, v);
    }
    h.insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    h.insert(
        "x-content-type-options",
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; connect-src 'self'; img-src 'self' data:; \
             frame-ancestors 'none'; base-uri 'none'; form-action 'none'",
        ),
    );
    r
}

fn json_response(status: StatusCode, v: &impl Serialize) -> Resp {
    match serde_json::to_vec(v) {
        Ok(b) => respond(status, "application/json", b),
        Err(_) => respond(StatusCode::INTERNAL_SERVER_ERROR, "text/plain", "json"),
    }
}

/// The request line, for log lines: method and the path cut to 120 printable characters.
struct Seen {
    peer: SocketAddr,
    method: String,
    path: String,
}

impl Seen {
    fn of(req: &Request<Incoming>, peer: SocketAddr) -> Self {
        let path: String = req
            .uri()
            .path()
            .chars()
            .take(120)
            .map(|c| if c.is_ascii_graphic() { c } else { '?' })
            .collect();
        Self {
            peer,
            method: req.method().as_str().chars().take(16).collect(),
            path,
        }
    }
}

fn refuse(ctx: &Ctx, seen: &Seen, status: StatusCode, why: &str) -> Resp {
    tracing::warn!(
        peer = %seen.peer,
        method = %seen.method,
        path = %seen.path,
        status = status.as_u16(),
        why,
        "request refused"
    );
    *lock(&ctx.refused).entry(status.as_u16()).or_insert(0) += 1;
    let mut r = json_response(status, &serde_json::json!({ "error": why }));
    if status == StatusCode::UNAUTHORIZED {
        r.headers_mut().insert(
            header::WWW_AUTHENTICATE,
            HeaderValue::from_static("Bearer realm=\"hsc-view e-stop\""),
        );
    }
    r
}

/// Every request.
pub(crate) async fn handle(
    req: Request<Incoming>,
    ctx: Arc<Ctx>,
    peer: SocketAddr,
) -> Result<Resp, Infallible> {
    let seen = Seen::of(&req, peer);
    if req.uri().to_string().len() > MAX_URI {
        return Ok(refuse(
            &ctx,
            &seen,
            StatusCode::URI_TOO_LONG,
            "URI too long",
        ));
    }
    if ctx.cfg.bind.ip().is_loopback() {
        let host = req
            .headers()
            .get(header::HOST)
            .and_then(|h| h.to_str().ok())
            .unwrap_or("");
        if !auth::loopback_host(host) {
            return Ok(refuse(
                &ctx,
                &seen,
                StatusCode::BAD_REQUEST,
                "Host is not this machine's loopback",
            ));
        }
    }
    let path = req.uri().path().to_string();
    let get = matches!(*req.method(), Method::GET | Method::HEAD);
    let r = match path.as_str() {
        "/api/estop" if req.method() == Method::POST => estop(req, &ctx, &seen).await,
        "/api/estop" => method_not_allowed(&ctx, &seen, "POST"),
        "/ws" if req.method() == Method::GET => upgrade(req, &ctx, &seen),
        "/api/scene" if get => respond(StatusCode::OK, "application/json", ctx.scene_json.clone()),
        "/api/stats" if get => json_response(StatusCode::OK, &stats(&ctx)),
        p if assets::find(p).is_some() && get => match assets::find(p) {
            Some(a) => respond(StatusCode::OK, a.content_type, a.body),
            None => refuse(&ctx, &seen, StatusCode::NOT_FOUND, "no such page"),
        },
        p if assets::find(p).is_some() || p == "/ws" || p.starts_with("/api/") && known_api(p) => {
            method_not_allowed(&ctx, &seen, "GET")
        }
        _ => refuse(&ctx, &seen, StatusCode::NOT_FOUND, "no such page"),
    };
    Ok(r)
}

fn known_api(p: &str) -> bool {
    matches!(p, "/api/scene" | "/api/stats")
}

fn method_not_allowed(ctx: &Ctx, seen: &Seen, allow: &'static str) -> Resp {
    let mut r = refuse(
        ctx,
        seen,
        StatusCode::METHOD_NOT_ALLOWED,
        "method not allowed",
    );
    r.headers_mut()
        .insert(header::ALLOW, HeaderValue::from_static(allow));
    r
}

/// `/api/stats`: the bus counts, each page's numbers, refusals, memory.
#[derive(Debug, Serialize)]
pub struct Stats {
    /// Time since the server started, s.
    pub uptime_s: f64,
    /// Bus messages taken in, per channel.
    pub bus: crate::state::BusCounts,
    /// Bus messages lost to the subscription's full queue (the bus thread fell behind).
    pub bus_dropped: u64,
    /// The pages connected now.
    pub clients: Vec<ClientStats>,
    /// Requests refused, by HTTP status code.
    pub refused: BTreeMap<u16, u64>,
    /// Connections closed for a malformed, too large or too slow HTTP request.
    pub bad_connections: u64,
    /// E-stops published.
    pub estops: u64,
    /// Resident memory, KiB (see [`rss_kb`]).
    pub rss_kb: u64,
    /// The display rate pages are fed at, Hz (to 0.001).
    pub rate_hz: f64,
    /// Whether an E-stop needs `Authorization: Bearer TOKEN`.
    pub token_required: bool,
}

fn stats(ctx: &Ctx) -> Stats {
    let bus = lock(&ctx.store).counts;
    let clients = lock(&ctx.clients)
        .values()
        .map(|c| ClientStats {
            connected_s: c.since.map_or(0.0, |s| s.elapsed().as_secs_f64()),
            ..c.clone()
        })
        .collect();
    Stats {
        uptime_s: ctx.started.elapsed().as_secs_f64(),
        bus,
        bus_dropped: ctx.bus_dropped.load(Ordering::Relaxed),
        clients,
        refused: lock(&ctx.refused).clone(),
        bad_connections: ctx.bad_connections.load(Ordering::Relaxed),
        estops: ctx.estops.load(Ordering::Relaxed),
        rss_kb: rss_kb(),
        rate_hz: (1e3 / ctx.cfg.period.as_secs_f64()).round() / 1e3,
        token_required: ctx.cfg.token.is_some(),
    }
}

/// Resident memory of this process, KiB (Linux; 0 elsewhere).
pub fn rss_kb() -> u64 {
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1)?.parse::<u64>().ok())
        .map_or(0, |pages| pages * 4)
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct EstopBody {
    #[serde(default)]
    reason: String,
}

async fn estop(req: Request<Incoming>, ctx: &Ctx, seen: &Seen) -> Resp {
    let h = req.headers();
    let declared = h
        .get(header::CONTENT_LENGTH)
        .and_then(|v| v.to_str().ok())
        .and_then(|v| v.parse::<u64>().ok());
    if declared.is_some_and(|n| n > MAX_ESTOP_BODY as u64) {
        return refuse(ctx, seen, StatusCode::PAYLOAD_TOO_LARGE, "body too large");
    }
    let json = h
        .get(header::CONTENT_TYPE)
        .and_then(|v| v.to_str().ok())
        .is_some_and(|v| v.trim_start().starts_with("application/json"));
    if !json {
        return refuse(
            ctx,
            seen,
            StatusCode::UNSUPPORTED_MEDIA_TYPE,
            "Content-Type must be application/json",
        );
    }
    if let Some(token) = &ctx.cfg.token {
        let given = h.get(header::AUTHORIZATION).and_then(|v| v.to_str().ok());
        if !auth::bearer_matches(given, token) {
            return refuse(
                ctx,
                seen,
                StatusCode::UNAUTHORIZED,
                "E-stop token missing or wrong",
            );
        }
    }
    let origin = h.get(header::ORIGIN).and_then(|v| v.to_str().ok());
    let host = h.get(header::HOST).and_then(|v| v.to_str().ok());
    if let (Some(origin), Some(host)) = (origin, host) {
        if origin != format!("http://{host}") {
            return refuse(ctx, seen, StatusCode::FORBIDDEN, "cross-origin E-stop");
        }
    }
    let body = match Limited::new(req.into_body(), MAX_ESTOP_BODY)
        .collect()
        .await
    {
        Ok(b) => b.to_bytes(),
        Err(_) => return refuse(ctx, seen, StatusCode::PAYLOAD_TOO_LARGE, "body too large"),
    };
    let parsed: EstopBody = if body.iter().all(|b| b.is_ascii_whitespace()) {
        EstopBody::default()
    } else {
        match serde_json::from_slice(&body) {
            Ok(b) => b,
            Err(_) => return refuse(ctx, seen, StatusCode::BAD_REQUEST, "malformed JSON body"),
        }
    };
    let utime = lcm::utime_now();
    let prev = ctx.estop_seq.fetch_max(utime, Ordering::AcqRel);
    let seq = if prev >= utime {
        ctx.estop_seq.fetch_add(1, Ordering::AcqRel) + 1
    } else {
        utime
    };
    let reason: String = parsed.reason.chars().take(200).collect();
    let msg = estop_t {
        utime,
        seq,
        source: format!("hsc-view {}", seen.peer),
        reason: if reason.is_empty() {
            "E-stop from hsc-view".into()
        } else {
            reason
        },
    };
    match channels::ESTOP.publish(&ctx.lcm, &msg) {
        Ok(()) => {
            ctx.estops.fetch_add(1, Ordering::Relaxed);
            tracing::warn!(peer = %seen.peer, seq, reason = %msg.reason, "E-stop published on HSC_ESTOP");
            json_response(
                StatusCode::OK,
                &serde_json::json!({ "ok": true, "seq": seq }),
            )
        }
        Err(e) => {
            tracing::error!(error = %e, "publishing HSC_ESTOP failed");
            json_response(
                StatusCode::INTERNAL_SERVER_ERROR,
                &serde_json::json!({ "error": format!("publishing HSC_ESTOP: {e}") }),
            )
        }
    }
}

fn header_has(req: &Request<Incoming>, name: header::HeaderName, token: &str) -> bool {
    req.headers().get_all(name).iter().any(|v| {
        v.to_str()
            .is_ok_and(|s| s.split(',').any(|p| p.trim().eq_ignore_ascii_case(token)))
    })
}

fn role_of(query: Option<&str>, driver_authority: bool) -> Result<Role, &'static str> {
    let mut role = None;
    for pair in query.unwrap_or("").split('&').filter(|p| !p.is_empty()) {
        match pair.split_once('=') {
            Some(("role", "driver")) => {
                role = Some(Role::Driver {
                    authority: driver_authority,
                })
            }
            Some(("role", "experimenter")) => role = Some(Role::Experimenter),
            Some(("role", _)) => return Err("role must be driver or experimenter"),
            _ => {}
        }
    }
    role.ok_or("role=driver or role=experimenter is required")
}

fn upgrade(mut req: Request<Incoming>, ctx: &Arc<Ctx>, seen: &Seen) -> Resp {
    let role = match role_of(req.uri().query(), ctx.cfg.driver_authority) {
        Ok(r) => r,
        Err(why) => return refuse(ctx, seen, StatusCode::BAD_REQUEST, why),
    };
    let key = req
        .headers()
        .get(header::SEC_WEBSOCKET_KEY)
        .map(|k| k.as_bytes().to_vec());
    let version_ok = req
        .headers()
        .get(header::SEC_WEBSOCKET_VERSION)
        .is_some_and(|v| v == "13");
    let (Some(key), true, true, true) = (
        key,
        version_ok,
        header_has(&req, header::CONNECTION, "upgrade"),
        header_has(&req, header::UPGRADE, "websocket"),
    ) else {
        return refuse(
            ctx,
            seen,
            StatusCode::BAD_REQUEST,
            "not a WebSocket handshake",
        );
    };
    if lock(&ctx.clients).len() >= ctx.cfg.max_clients {
        return refuse(
            ctx,
            seen,
            StatusCode::SERVICE_UNAVAILABLE,
            "too many pages connected",
        );
    }
    let id = ctx.next_client.fetch_add(1, Ordering::Relaxed);
    let role_name = match role {
        Role::Driver { .. } => "driver",
        Role::Experimenter => "experimenter",
    };
    lock(&ctx.clients).insert(
        id,
        ClientStats {
            id,
            role: role_name,
            peer: seen.peer.to_string(),
            connected_s: 0.0,
            frames: 0,
            bytes: 0,
            skipped: 0,
            slow_sends: 0,
            pending_bytes: 0,
            page: None,
            since: Some(Instant::now()),
        },
    );
    let on_upgrade = hyper::upgrade::on(&mut req);
    let ctx2 = Arc::clone(ctx);
    let peer = seen.peer;
    tokio::spawn(async move {
        match on_upgrade.await {
            Ok(up) => {
                let cfg = WebSocketConfig::default()
                    .max_message_size(Some(MAX_PAGE_MESSAGE))
                    .max_frame_size(Some(MAX_PAGE_MESSAGE));
                let ws =
                    WebSocketStream::from_raw_socket(TokioIo::new(up), WsRole::Server, Some(cfg))
                        .await;
                tracing::info!(client = id, role = role_name, %peer, "page connected");
                page(ws, &ctx2, id, role).await;
            }
            Err(e) => tracing::warn!(client = id, %peer, error = %e, "WebSocket upgrade failed"),
        }
        lock(&ctx2.clients).remove(&id);
    });
    let mut r = respond(StatusCode::SWITCHING_PROTOCOLS, "text/plain", Bytes::new());
    let h = r.headers_mut();
    h.remove(header::CONTENT_TYPE);
    h.insert(header::UPGRADE, HeaderValue::from_static("websocket"));
    h.insert(header::CONNECTION, HeaderValue::from_static("Upgrade"));
    if let Ok(v) =
        HeaderValue::from_str(&tokio_tungstenite::tungstenite::handshake::derive_accept_key(&key))
    {
        h.insert(header::SEC_WEBSOCKET_ACCEPT, v);
    }
    r
}

type Ws = WebSocketStream<TokioIo<hyper::upgrade::Upgraded>>;

/// FNV-1a 64 of the scene's JSON, hex: the scene's identity for the pages.
fn scene_id(json: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in json {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// One page's task: frames out at the display rate, the page's statistics in.
async fn page(ws: Ws, ctx: &Ctx, id: u64, role: Role) {
    let (mut tx, mut rx) = ws.split();
    let period = ctx.cfg.period;
    let stall = ctx.cfg.stall_timeout;
    let hello = serde_json::json!({
        "t": "hello",
        "client": id,
        "role": if role == Role::Experimenter { "experimenter" } else { "driver" },
        "rate_hz": (1e3 / period.as_secs_f64()).round() / 1e3,
        "authority": matches!(role, Role::Driver { authority: true } | Role::Experimenter),
        "token_required": ctx.cfg.token.is_some(),
        // Which scene this server serves: a page that loaded another one (hsc-trial restarts
        // hsc-view with each trial's scenario) reloads.
        "scene": scene_id(&ctx.scene_json),
        "version": env!("CARGO_PKG_VERSION"),
        "server_u": lcm::utime_now(),
    });
    if tx.send(WsMessage::text(hello.to_string())).await.is_err() {
        return;
    }
    let mut cur = Cursor::default();
    let mut tick = tokio::time::interval(period);
    tick.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let mut shutdown = ctx.shutdown.clone();
    let mut bad_messages = 0u32;
    loop {
        tokio::select! {
            _ = tick.tick() => {
                let text = {
                    let store = lock(&ctx.store);
                    let f = store.frame(&mut cur, role, lcm::utime_now());
                    if f.is_empty() { None } else { serde_json::to_string(&f).ok() }
                };
                let Some(text) = text else { continue };
                let len = text.len() as u64;
                if let Some(c) = lock(&ctx.clients).get_mut(&id) {
                    c.pending_bytes = len;
                    c.skipped = cur.skipped;
                }
                let t0 = Instant::now();
                let sent = tokio::time::timeout(stall, tx.send(WsMessage::text(text))).await;
                let slow = t0.elapsed() > period;
                if let Some(c) = lock(&ctx.clients).get_mut(&id) {
                    c.pending_bytes = 0;
                    if matches!(sent, Ok(Ok(()))) {
                        c.frames += 1;
                        c.bytes += len;
                    }
                    c.slow_sends += u64::from(slow);
                }
                match sent {
                    Ok(Ok(())) => {}
                    Ok(Err(e)) => {
                        tracing::debug!(client = id, error = %e, "page gone");
                        break;
                    }
                    Err(_) => {
                        tracing::warn!(client = id, stall_s = stall.as_secs_f64(), "page took nothing: disconnected");
                        break;
                    }
                }
            }
            m = rx.next() => match m {
                None | Some(Ok(WsMessage::Close(_))) => break,
                Some(Ok(WsMessage::Text(t))) => {
                    match serde_json::from_str::<PageMessage>(t.as_str()) {
                        Ok(m) if m.t == "stats" => {
                            if let Some(c) = lock(&ctx.clients).get_mut(&id) {
                                c.page = Some(m.stats);
                            }
                        }
                        _ => {
                            bad_messages += 1;
                            if bad_messages <= 5 {
                                tracing::warn!(client = id, len = t.len(), "malformed message from a page (ignored)");
                            }
                        }
                    }
                }
                Some(Ok(WsMessage::Binary(b))) => {
                    bad_messages += 1;
                    if bad_messages <= 5 {
                        tracing::warn!(client = id, len = b.len(), "binary message from a page (ignored)");
                    }
                }
                Some(Ok(_)) => {}
                Some(Err(e)) => {
                    tracing::warn!(client = id, error = %e, "page's WebSocket failed: disconnected");
                    break;
                }
            },
            _ = shutdown.changed() => {
                let _ = tokio::time::timeout(Duration::from_millis(200), tx.send(WsMessage::Close(None))).await;
                break;
            }
        }
    }
    tracing::info!(
        client = id,
        frames = lock(&ctx.clients).get(&id).map_or(0, |c| c.frames),
        "page disconnected"
    );
}

/// The bus thread: every message into the store, until `stop`.
fn bus(lcm: &Lcm, ctx: &Ctx, stop: &AtomicBool) -> anyhow::Result<()> {
    let sub = lcm
        // One subscription for all of them (a regex alternation; the names have no
        // metacharacters), so the store sees them in arrival order.
        .subscribe(&READ.join("|"), SubscribeOptions::latest(8192))
        .context("subscribing")?;
    while !stop.load(Ordering::Acquire) {
        let Some(m) = sub
            .recv_timeout(Duration::from_millis(100))
            .context("receiving")?
        else {
            continue;
        };
        let mut store = lock(&ctx.store);
        let ok = match m.channel.as_str() {
            names::VEHICLE_STATE => vehicle_state_t::decode(&m.data).map(|v| store.vehicle(&v)),
            names::WHEEL_STATE => wheel_state_t::decode(&m.data).map(|v| store.wheel(&v)),
            names::AUTHORITY => authority_t::decode(&m.data).map(|v| store.authority(&v)),
            names::STATUS => status_t::decode(&m.data).map(|v| store.status(&v)),
            names::EVENT => event_t::decode(&m.data).map(|v| store.event(&v)),
            names::TRIAL_CMD => trial_cmd_t::decode(&m.data).map(|v| store.trial_cmd(&v)),
            _ => Ok(()),
        };
        if ok.is_err() {
            store.bad();
            drop(store);
            tracing::debug!(channel = %m.channel, "undecodable message");
        }
        ctx.bus_dropped.store(sub.dropped(), Ordering::Relaxed);
    }
    Ok(())
}

/// `hsc-view`: load, bind, serve until interrupted.
pub fn run(cli: &Cli) -> anyhow::Result<ExitCode> {
    let scenario = crate::load_scenario(&cli.scenario)?;
    if !(cli.rate_hz.is_finite() && (1.0..=1000.0).contains(&cli.rate_hz)) {
        anyhow::bail!(hsc_cli::InvalidInput(format!(
            "--rate-hz must be within 1..=1000, got {}",
            cli.rate_hz
        )));
    }
    if !(cli.stall_timeout_s.is_finite() && cli.stall_timeout_s > 0.0) {
        anyhow::bail!(hsc_cli::InvalidInput(format!(
            "--stall-timeout-s must be positive, got {}",
            cli.stall_timeout_s
        )));
    }
    let token = auth::estop_token(cli.bind, cli.token.as_deref(), auth::random_token).map_err(
        |e| match e {
            auth::TokenError::Shape => anyhow::Error::new(hsc_cli::InvalidInput(e.to_string())),
            other => anyhow::Error::new(other),
        },
    )?;
    let scene = Scene::new(&scenario);
    let scene_json = Bytes::from(serde_json::to_vec(&scene).context("scene to JSON")?);
    let lcm = Lcm::new(&cli.bus.lcm_url).with_context(|| format!("opening {}", cli.bus.lcm_url))?;
    let stop = hsc_cli::shutdown_flag().context("installing signal handlers")?;
    let (shutdown_tx, shutdown_rx) = watch::channel(false);
    let ctx = Arc::new(Ctx {
        cfg: Config {
            bind: cli.bind,
            token: token.clone(),
            period: Duration::from_secs_f64(1.0 / cli.rate_hz),
            driver_authority: cli.driver_authority,
            max_clients: cli.max_clients,
            stall_timeout: Duration::from_secs_f64(cli.stall_timeout_s),
        },
        store: Mutex::new(Store::new()),
        scene_json,
        lcm: lcm.clone(),
        clients: Mutex::new(BTreeMap::new()),
        next_client: AtomicU64::new(1),
        connections: AtomicUsize::new(0),
        refused: Mutex::new(BTreeMap::new()),
        bad_connections: AtomicU64::new(0),
        bus_dropped: AtomicU64::new(0),
        estop_seq: AtomicI64::new(0),
        estops: AtomicU64::new(0),
        started: Instant::now(),
        shutdown: shutdown_rx,
    });
    let bus_thread = {
        let ctx = Arc::clone(&ctx);
        let stop = Arc::clone(&stop);
        std::thread::Builder::new()
            .name("hsc-view-bus".into())
            .spawn(move || bus(&lcm, &ctx, &stop))
            .context("starting the bus thread")?
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the runtime")?;
    let served = rt.block_on(serve(Arc::clone(&ctx), &scene, token, &stop, shutdown_tx));
    stop.store(true, Ordering::Release);
    rt.shutdown_timeout(Duration::from_secs(1));
    match bus_thread.join() {
        Ok(r) => r?,
        Err(_) => anyhow::bail!("the bus thread panicked"),
    }
    served?;
    Ok(ExitCode::SUCCESS)
}

async fn serve(
    ctx: Arc<Ctx>,
    scene: &Scene,
    token: Option<String>,
    stop: &AtomicBool,
    shutdown: watch::Sender<bool>,
) -> anyhow::Result<()> {
    let listener = TcpListener::bind(ctx.cfg.bind)
        .await
        .with_context(|| format!("binding {}", ctx.cfg.bind))?;
    let local = listener.local_addr().context("local address")?;
    let base = format!("http://{local}");
    let frag = token
        .as_ref()
        .map_or(String::new(), |t| format!("#token={t}"));
    // One line for scripts first (the port when bound to :0), then the two pages. A closed
    // stdout is not an error for a server.
    let mut banner = format!(
        "hsc-view listening on {base}\n  driver's view:       {base}/\n  \
         experimenter's view: {base}/experimenter{frag}\n"
    );
    if let Some(t) = &token {
        banner.push_str(&format!("  E-stop token:        {t}\n"));
    }
    {
        use std::io::Write;
        let mut out = std::io::stdout().lock();
        let _ = out.write_all(banner.as_bytes()).and_then(|()| out.flush());
    }
    tracing::info!(
        url = %base,
        scenario = %scene.name,
        token_required = token.is_some(),
        rate_hz = (1e3 / ctx.cfg.period.as_secs_f64()).round() / 1e3,
        "hsc-view serving"
    );
    let mut ticker = tokio::time::interval(Duration::from_millis(100));
    loop {
        tokio::select! {
            r = listener.accept() => {
                let (stream, peer) = match r {
                    Ok(x) => x,
                    Err(e) => {
                        tracing::warn!(error = %e, "accept failed");
                        tokio::time::sleep(Duration::from_millis(50)).await;
                        continue;
                    }
                };
                if ctx.connections.load(Ordering::Relaxed) >= MAX_CONNECTIONS {
                    tracing::warn!(%peer, "too many connections: closed");
                    continue;
                }
                let _ = stream.set_nodelay(true);
                ctx.connections.fetch_add(1, Ordering::Relaxed);
                let ctx = Arc::clone(&ctx);
                tokio::spawn(async move {
                    let c2 = Arc::clone(&ctx);
                    let svc = hyper::service::service_fn(move |req| handle(req, Arc::clone(&c2), peer));
                    let conn = hyper::server::conn::http1::Builder::new()
                        .timer(TokioTimer::new())
                        .header_read_timeout(Duration::from_secs(10))
                        .max_buf_size(16 * 1024)
                        .serve_connection(TokioIo::new(stream), svc)
                        .with_upgrades();
                    if let Err(e) = conn.await {
                        if e.is_parse() || e.is_parse_too_large() || e.is_timeout() || e.is_parse_status() {
                            ctx.bad_connections.fetch_add(1, Ordering::Relaxed);
                            tracing::warn!(%peer, error = %e, "malformed or slow HTTP request: answered and closed");
                        } else {
                            tracing::debug!(%peer, error = %e, "connection ended");
                        }
                    }
                    ctx.connections.fetch_sub(1, Ordering::Relaxed);
                });
            }
            _ = ticker.tick() => {
                if stop.load(Ordering::Acquire) {
                    break;
                }
            }
        }
    }
    tracing::info!("hsc-view stopping");
    let _ = shutdown.send(true);
    tokio::time::sleep(Duration::from_millis(300)).await;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_websocket_role_is_required_and_checked() {
        assert_eq!(
            role_of(Some("role=driver"), false),
            Ok(Role::Driver { authority: false })
        );
        assert_eq!(
            role_of(Some("x=1&role=driver"), true),
            Ok(Role::Driver { authority: true })
        );
        assert_eq!(
            role_of(Some("role=experimenter"), false),
            Ok(Role::Experimenter)
        );
        assert!(role_of(Some("role=admin"), false).is_err());
        assert!(role_of(None, false).is_err());
    }

    #[test]
    fn page_statistics_parse_and_junk_does_not() {
        let m: PageMessage = serde_json::from_str(
            r#"{"t":"stats","frames":5,"fps":59.9,"age_p50_ms":3.5,"extra":1}"#,
        )
        .expect("stats");
        assert_eq!((m.t.as_str(), m.stats.frames), ("stats", 5));
        assert!(serde_json::from_str::<PageMessage>(r#"{"frames":"x"}"#).is_err());
        assert!(serde_json::from_str::<PageMessage>("not json").is_err());
    }
}
