//! `hsc-log live`: a Foxglove WebSocket server (the published ws-protocol v1, subprotocol
//! `foxglove.websocket.v1`) relaying the bus live to Foxglove or Lichtblick ("Open
//! connection" -> Foxglove WebSocket -> ws://127.0.0.1:8765).
//!
//! Every LCM (channel, type) seen on the bus is advertised as a channel with `json` encoding and
//! the same JSON Schema as the MCAP export ([`super::jsonschema`]); vehicle states also feed the
//! Foxglove views of [`super::foxglove`]. A client subscribes to channels and gets each message
//! as a binary frame: opcode 1, subscription id (u32 LE), receive time in ns (u64 LE), the JSON.
//!
//! Threads: the bus loop (decode, advertise, fan out), an acceptor, one per client. A client
//! that cannot keep up loses messages (a bounded queue per client), never the bus loop's pace.

use std::collections::{BTreeMap, HashMap};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::process::ExitCode;
use std::sync::atomic::Ordering;
use std::sync::mpsc::{Receiver, SyncSender, TrySendError, sync_channel};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Args;
use lcm::{Lcm, SubscribeOptions};
use serde_json::{Value as Json, json};
use tungstenite::handshake::server::{ErrorResponse, Request, Response};
use tungstenite::http::HeaderValue;
use tungstenite::{Message, WebSocket};

use super::docs::Docs;
use super::foxglove::{schemas as view_schemas, topic_of, views};
use super::jsonschema::schema_of;
use crate::cli::{BusArgs, InvalidInput};
use crate::log::args::TypesArg;
use crate::log::input::registry;
use crate::schema::Decoder;

/// The subprotocol of the Foxglove WebSocket protocol, version 1.
pub const SUBPROTOCOL: &str = "foxglove.websocket.v1";
/// Messages queued per client before it loses some.
const CLIENT_QUEUE: usize = 4096;

/// `hsc-log live`.
#[derive(Debug, Args)]
pub struct LiveArgs {
    /// The LCM URL.
    #[command(flatten)]
    pub bus: BusArgs,
    /// Address to serve on (Foxglove's default port; loopback unless you choose otherwise).
    #[arg(long, default_value = "127.0.0.1:8765", value_name = "ADDR")]
    pub listen: SocketAddr,
    /// Channels to relay, a regex anchored at both ends.
    #[arg(short, long, default_value = ".*")]
    pub channel: String,
    /// Extra schemas.
    #[command(flatten)]
    pub types: TypesArg,
    /// Stop by itself after this many seconds.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
}

/// One advertised channel.
#[derive(Debug, Clone)]
struct Channel {
    id: u32,
    topic: String,
    schema_name: String,
    schema: String,
}

impl Channel {
    fn advert(&self) -> Json {
        json!({ "id": self.id, "topic": self.topic, "encoding": "json",
            "schemaName": self.schema_name, "schema": self.schema,
            "schemaEncoding": "jsonschema" })
    }
}

/// What the bus loop sends a client thread.
#[derive(Debug, Clone)]
enum Out {
    Text(Arc<String>),
    Data {
        channel: u32,
        time_ns: u64,
        json: Arc<Vec<u8>>,
    },
}

/// The advertised channels and the connected clients.
#[derive(Debug, Default)]
struct Hub {
    channels: Vec<Channel>,
    clients: Vec<SyncSender<Out>>,
    lost: u64,
    /// Static messages (the scenario's scene) sent to whoever subscribes to their channel.
    latched: Vec<(u32, u64, Arc<Vec<u8>>)>,
}

impl Hub {
    fn broadcast(&mut self, out: &Out) {
        let mut lost = 0;
        self.clients.retain(|c| match c.try_send(out.clone()) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                lost += 1;
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        });
        self.lost += lost;
    }

    fn advertise(&mut self, ch: Channel) -> u32 {
        let id = ch.id;
        let text = json!({ "op": "advertise", "channels": [ch.advert()] }).to_string();
        self.channels.push(ch);
        self.broadcast(&Out::Text(Arc::new(text)));
        id
    }
}

/// `hsc-log live`: relays the bus to Foxglove WebSocket clients until a signal or `--duration`.
pub fn run(
    args: &LiveArgs,
    scenario: Option<&std::path::Path>,
    quiet: bool,
) -> anyhow::Result<ExitCode> {
    let scenario = scenario.map(super::scene::load).transpose()?;
    let reg = registry(args.types.types.as_deref())?;
    let docs = Docs::load(args.types.types.as_deref());
    let term = hsc_cli::shutdown_flag().context("installing signal handlers")?;
    let lcm = Lcm::new(&args.bus.lcm_url).map_err(|e| InvalidInput(format!("--lcm-url: {e}")))?;
    let sub = lcm
        .subscribe(&args.channel, SubscribeOptions::unlimited())
        .map_err(|e| InvalidInput(format!("--channel {:?}: {e}", args.channel)))?;
    let listener =
        TcpListener::bind(args.listen).with_context(|| format!("listening on {}", args.listen))?;
    let addr = listener.local_addr()?;
    // Tests and scripts read the address from stdout (port 0 picks a free one).
    println!("ws://{addr}");
    if !quiet {
        eprintln!(
            "relaying {:?} from {} to Foxglove at ws://{addr} ({SUBPROTOCOL})",
            args.channel, args.bus.lcm_url
        );
    }
    let hub = Arc::new(Mutex::new(Hub::default()));
    if let Some(sc) = &scenario {
        // The scene is static: advertised from the start and sent to each client that
        // subscribes to it (stamped with the time the relay started).
        let schema = view_schemas()
            .into_iter()
            .find(|(n, _)| *n == "foxglove.SceneUpdate")
            .map(|(_, s)| s.to_string())
            .unwrap_or_default();
        let now_ns = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX));
        let body = serde_json::to_vec(&super::scene::track_scene(sc, now_ns))?;
        let mut h = lock(&hub);
        let id = h.channels.len() as u32 + 1;
        h.advertise(Channel {
            id,
            topic: super::scene::TRACK_TOPIC.to_owned(),
            schema_name: "foxglove.SceneUpdate".to_owned(),
            schema,
        });
        h.latched.push((id, now_ns, Arc::new(body)));
    }
    {
        let hub = Arc::clone(&hub);
        thread::Builder::new()
            .name("hsc-log-live-accept".into())
            .spawn(move || accept_loop(listener, hub))
            .context("starting the acceptor")?;
    }

    let started = Instant::now();
    let deadline = args.duration.map(Duration::from_secs_f64);
    let mut routes: HashMap<(String, u64), Option<u32>> = HashMap::new();
    let mut view_ids: BTreeMap<&'static str, u32> = BTreeMap::new();
    let mut schemas: HashMap<String, String> = HashMap::new();
    let mut dec = Decoder::new(&reg);
    let vehicle = reg.index_of(super::foxglove::VEHICLE_TYPE);
    while !term.load(Ordering::Acquire) && deadline.is_none_or(|d| started.elapsed() < d) {
        let Some(m) = sub
            .recv_timeout(Duration::from_millis(50))
            .context("receiving")?
        else {
            continue;
        };
        let fp = m
            .data
            .get(..8)
            .and_then(|h| h.try_into().ok())
            .map_or(0, u64::from_be_bytes);
        let key = (m.channel.clone(), fp);
        let time_ns = u64::try_from(m.recv_utime)
            .unwrap_or(0)
            .saturating_mul(1000);
        let route = match routes.get(&key) {
            Some(r) => *r,
            None => {
                let r = reg.by_fingerprint(fp).map(|t| {
                    let name = t.name.to_string();
                    let schema = schemas
                        .entry(name.clone())
                        .or_insert_with(|| {
                            schema_of(&reg, &docs, &name)
                                .unwrap_or_default()
                                .to_string()
                        })
                        .clone();
                    let mut h = lock(&hub);
                    let id = h.channels.len() as u32 + 1;
                    h.advertise(Channel {
                        id,
                        topic: m.channel.clone(),
                        schema_name: name,
                        schema,
                    })
                });
                routes.insert(key, r);
                r
            }
        };
        let Some(id) = route else { continue };
        let mut body = Vec::with_capacity(m.data.len() * 3);
        let Ok(ty) = dec.append_json(&m.data, &mut body) else {
            continue;
        };
        let mut h = lock(&hub);
        h.broadcast(&Out::Data {
            channel: id,
            time_ns,
            json: Arc::new(body),
        });
        // Only vehicle states are decoded a second time, into the value tree the views read.
        let value = if Some(ty) == vehicle {
            reg.decode(&m.data).ok()
        } else {
            None
        };
        if let Some(vs) = value.and_then(|(_, v)| views(&v, time_ns)) {
            for (schema_name, msg) in vs {
                let id = match view_ids.get(schema_name) {
                    Some(&id) => id,
                    None => {
                        let schema = view_schemas()
                            .into_iter()
                            .find(|(n, _)| *n == schema_name)
                            .map(|(_, s)| s.to_string())
                            .unwrap_or_default();
                        let id = h.channels.len() as u32 + 1;
                        h.advertise(Channel {
                            id,
                            topic: topic_of(schema_name).to_owned(),
                            schema_name: schema_name.to_owned(),
                            schema,
                        });
                        view_ids.insert(schema_name, id);
                        id
                    }
                };
                h.broadcast(&Out::Data {
                    channel: id,
                    time_ns,
                    json: Arc::new(serde_json::to_vec(&msg)?),
                });
            }
        }
    }
    let lost = lock(&hub).lost;
    if lost > 0 {
        tracing::warn!(lost, "messages not relayed to clients that fell behind");
    }
    Ok(ExitCode::SUCCESS)
}

fn lock(hub: &Mutex<Hub>) -> std::sync::MutexGuard<'_, Hub> {
    // A client thread that panicked holding the lock left consistent data (pushes only).
    hub.lock().unwrap_or_else(|p| p.into_inner())
}

fn accept_loop(listener: TcpListener, hub: Arc<Mutex<Hub>>) {
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let hub = Arc::clone(&hub);
        let spawned = thread::Builder::new()
            .name("hsc-log-live-client".into())
            .spawn(move || {
                if let Err(e) = serve(stream, &hub) {
                    tracing::debug!("client: {e:#}");
                }
            });
        if let Err(e) = spawned {
            tracing::warn!("cannot start a client thread: {e}");
        }
    }
}

/// The handshake: only clients offering the Foxglove subprotocol are accepted.
#[allow(clippy::result_large_err)]
fn negotiate(req: &Request, mut resp: Response) -> Result<Response, ErrorResponse> {
    let offered = req
        .headers()
        .get_all("Sec-WebSocket-Protocol")
        .iter()
        .filter_map(|v| v.to_str().ok())
        .flat_map(|v| v.split(','))
        .any(|p| p.trim() == SUBPROTOCOL);
    if !offered {
        let mut err = ErrorResponse::new(Some(format!("subprotocol {SUBPROTOCOL} required")));
        *err.status_mut() = tungstenite::http::StatusCode::BAD_REQUEST;
        return Err(err);
    }
    resp.headers_mut().insert(
        "Sec-WebSocket-Protocol",
        HeaderValue::from_static(SUBPROTOCOL),
    );
    Ok(resp)
}

fn serve(stream: TcpStream, hub: &Mutex<Hub>) -> anyhow::Result<()> {
    let mut ws = tungstenite::accept_hdr(stream, negotiate)
        .map_err(|e| anyhow::anyhow!("handshake: {e}"))?;
    ws.get_ref()
        .set_read_timeout(Some(Duration::from_millis(20)))?;
    let (tx, rx) = sync_channel(CLIENT_QUEUE);
    {
        let mut h = lock(hub);
        let info = json!({ "op": "serverInfo", "name": format!("hsc-log {}", env!("CARGO_PKG_VERSION")),
            "capabilities": [], "supportedEncodings": [], "metadata": {},
            "sessionId": format!("{}", std::process::id()) });
        ws.send(Message::text(info.to_string()))?;
        if !h.channels.is_empty() {
            let all: Vec<Json> = h.channels.iter().map(Channel::advert).collect();
            ws.send(Message::text(
                json!({ "op": "advertise", "channels": all }).to_string(),
            ))?;
        }
        h.clients.push(tx);
    }
    let latched = lock(hub).latched.clone();
    client_loop(&mut ws, &rx, &latched)
}

/// Subscription ids by channel id, as the client asked.
fn client_loop(
    ws: &mut WebSocket<TcpStream>,
    rx: &Receiver<Out>,
    latched: &[(u32, u64, Arc<Vec<u8>>)],
) -> anyhow::Result<()> {
    let mut subs: HashMap<u32, u32> = HashMap::new();
    loop {
        match ws.read() {
            Ok(Message::Text(t)) => {
                for ch in on_request(&t, &mut subs) {
                    for (id, time_ns, json) in latched.iter().filter(|l| l.0 == ch) {
                        if let Some(&sub) = subs.get(id) {
                            ws.send(Message::binary(frame(sub, *time_ns, json)))?;
                        }
                    }
                }
            }
            Ok(Message::Close(_)) => return Ok(()),
            Ok(_) => {}
            Err(tungstenite::Error::Io(e))
                if matches!(
                    e.kind(),
                    std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                ) => {}
            Err(tungstenite::Error::ConnectionClosed | tungstenite::Error::AlreadyClosed) => {
                return Ok(());
            }
            Err(e) => return Err(e.into()),
        }
        while let Ok(out) = rx.try_recv() {
            match out {
                Out::Text(t) => ws.send(Message::text(t.as_str()))?,
                Out::Data {
                    channel,
                    time_ns,
                    json,
                } => {
                    let Some(&sub) = subs.get(&channel) else {
                        continue;
                    };
                    ws.send(Message::binary(frame(sub, time_ns, &json)))?;
                }
            }
        }
    }
}

/// `subscribe` / `unsubscribe`; anything else a client may send is ignored (this server
/// advertises no capabilities).
/// A binary message-data frame: opcode 1, subscription id, time (ns), payload.
fn frame(sub: u32, time_ns: u64, json: &[u8]) -> Vec<u8> {
    let mut f = Vec::with_capacity(13 + json.len());
    f.push(1u8);
    f.extend_from_slice(&sub.to_le_bytes());
    f.extend_from_slice(&time_ns.to_le_bytes());
    f.extend_from_slice(json);
    f
}

/// Returns the channels newly subscribed to.
fn on_request(text: &str, subs: &mut HashMap<u32, u32>) -> Vec<u32> {
    let mut added = Vec::new();
    let Ok(req) = serde_json::from_str::<Json>(text) else {
        return added;
    };
    match req["op"].as_str() {
        Some("subscribe") => {
            for s in req["subscriptions"].as_array().into_iter().flatten() {
                let (Some(id), Some(ch)) = (s["id"].as_u64(), s["channelId"].as_u64()) else {
                    continue;
                };
                if let (Ok(id), Ok(ch)) = (u32::try_from(id), u32::try_from(ch)) {
                    subs.insert(ch, id);
                    added.push(ch);
                }
            }
        }
        Some("unsubscribe") => {
            for id in req["subscriptionIds"].as_array().into_iter().flatten() {
                if let Some(id) = id.as_u64() {
                    subs.retain(|_, s| u64::from(*s) != id);
                }
            }
        }
        _ => {}
    }
    added
}
