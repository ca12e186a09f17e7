//! `hsc-log synth` (hidden): a deterministic synthetic session for benchmarks and tests, written
//! with the log writer. The traffic resembles `hscd --sim-scenario`: `HSC_WHEEL_STATE` at 1 kHz,
//! `HSC_AUTHORITY` and `HSC_VEHICLE_STATE` at 100 Hz, both intents (variable-length previews,
//! strings) at 50 Hz, `HSC_STATUS` at 10 Hz, `HSC_EVENT` every 5 s; every other built-in type
//! once a second on its own channel. Messages are filled from the schemas (any `hsc` type,
//! including ones added later), with full-precision floats from a fixed-seed generator, so the
//! same arguments give the same bytes.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use hsc_lcmtypes::channels::names;
use lcm::log::LogWriter;
use lcm_gen::ir::Primitive;

use crate::schema::Registry;
use crate::schema::registry::{DimLayout, Elem};

/// `hsc-log synth` (hidden): a synthetic session for the benchmarks.
#[derive(Debug, Args)]
pub struct SynthArgs {
    /// Log file to write (overwritten).
    #[arg(short, long)]
    pub out: PathBuf,
    /// Stop after the first millisecond that takes the file to this many MiB.
    #[arg(long, default_value_t = 1024.0, value_name = "MB")]
    pub size_mb: f64,
    /// Generator seed.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

/// Channels, types and periods in milliseconds.
const SCHEDULE: &[(&str, &str, u64)] = &[
    (names::WHEEL_STATE, "hsc.wheel_state_t", 1),
    (names::AUTHORITY, "hsc.authority_t", 10),
    (names::VEHICLE_STATE, "hsc.vehicle_state_t", 10),
    (names::HUMAN_INTENT, "hsc.human_intent_t", 20),
    (names::AUTOMATION_INTENT, "hsc.automation_intent_t", 20),
    (names::STATUS, "hsc.status_t", 100),
    (names::EVENT, "hsc.event_t", 5000),
];

/// Session start, µs since the Unix epoch (2026-01-01).
const START_US: i64 = 1_767_225_600_000_000;

/// splitmix64: small, fast, and the same everywhere.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator seeded with `seed`.
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [-1, 1), 53 bits.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// Per-message context for the generic filler.
#[derive(Debug)]
pub struct Fill<'a> {
    /// The random source.
    pub rng: &'a mut Rng,
    /// The message's time, µs since the Unix epoch.
    pub utime: i64,
    /// A per-message counter (sequence numbers).
    pub counter: i64,
    /// Length chosen for variable dimensions.
    pub var_len: i64,
}

/// Encodes a message of registry type `idx` (fingerprint + body) with values from `f`.
pub fn encode(reg: &Registry, idx: usize, f: &mut Fill<'_>, out: &mut Vec<u8>) {
    out.extend_from_slice(&reg.types[idx].fingerprint.to_be_bytes());
    body(reg, idx, f, out, 0);
}

fn body(reg: &Registry, idx: usize, f: &mut Fill<'_>, out: &mut Vec<u8>, depth: usize) {
    let t = &reg.types[idx];
    let mut sizes = vec![0i64; t.members.len()];
    for (i, m) in t.members.iter().enumerate() {
        let mut count: i64 = 1;
        for d in &m.dims {
            count *= match *d {
                DimLayout::Fixed(n) => n as i64,
                DimLayout::Member(j) => sizes.get(j).copied().unwrap_or(0),
            };
        }
        for _ in 0..count.max(0) {
            match m.elem {
                Elem::Struct(j) if depth < 8 => body(reg, j, f, out, depth + 1),
                // A type containing itself: stop with an empty-as-possible body.
                Elem::Struct(_) => {}
                Elem::Prim(p) => {
                    let sizes_dim = m.slot.is_some() && m.dims.is_empty();
                    let v = prim(p, &m.name, sizes_dim, f, out);
                    if m.dims.is_empty() {
                        sizes[i] = v;
                    }
                }
            }
        }
    }
}

/// Writes one primitive; returns it as an integer (for dimension members).
fn prim(p: Primitive, name: &str, sizes_dim: bool, f: &mut Fill<'_>, out: &mut Vec<u8>) -> i64 {
    let int = |f: &mut Fill<'_>| -> i64 {
        if sizes_dim {
            f.var_len
        } else if name == "utime" || name.ends_with("_utime") {
            f.utime
        } else if matches!(name, "tick" | "seq" | "step") || name.ends_with("_received") {
            f.counter
        } else {
            (f.rng.next_u64() % 2000) as i64 - 1000
        }
    };
    match p {
        Primitive::Int8 => {
            let v = (f.rng.next_u64() % 8) as i8;
            out.push(v as u8);
            i64::from(v)
        }
        Primitive::Byte => {
            let v = (f.rng.next_u64() % 256) as u8;
            out.push(v);
            i64::from(v)
        }
        Primitive::Int16 => {
            let v = int(f) as i16;
            out.extend_from_slice(&v.to_be_bytes());
            i64::from(v)
        }
        Primitive::Int32 => {
            let v = int(f) as i32;
            out.extend_from_slice(&v.to_be_bytes());
            i64::from(v)
        }
        Primitive::Int64 => {
            let v = int(f);
            out.extend_from_slice(&v.to_be_bytes());
            v
        }
        Primitive::Boolean => {
            out.push(u8::from(f.rng.next_u64() & 1 == 1));
            0
        }
        Primitive::Float => {
            let v = (f.rng.unit() * 10.0) as f32;
            out.extend_from_slice(&v.to_bits().to_be_bytes());
            0
        }
        Primitive::Double => {
            // Magnitudes like the rig's: angles, torques, gains, times in µs.
            let scale = [0.5, 3.0, 40.0, 2500.0][(f.rng.next_u64() % 4) as usize];
            let v = f.rng.unit() * scale;
            out.extend_from_slice(&v.to_bits().to_be_bytes());
            0
        }
        Primitive::String => {
            let text: &[u8] = match f.rng.next_u64() % 3 {
                0 => b"sim",
                1 => b"paper-noncoop",
                _ => b"hscd 0.1.0",
            };
            out.extend_from_slice(&(text.len() as i32 + 1).to_be_bytes());
            out.extend_from_slice(text);
            out.push(0);
            0
        }
    }
}

/// Writes the session to `out` until it holds `size_bytes`; returns (events, bytes).
pub fn write_session(
    reg: &Registry,
    out: &std::path::Path,
    size_bytes: u64,
    seed: u64,
) -> anyhow::Result<(u64, u64)> {
    let mut w = LogWriter::create(out).with_context(|| format!("creating {}", out.display()))?;
    let mut sched: Vec<(String, usize, u64)> = SCHEDULE
        .iter()
        .filter_map(|(ch, ty, p)| Some(((*ch).to_owned(), reg.index_of_name(ty)?, *p)))
        .collect();
    // Every other hsc type once a second, so every schema is exercised.
    for (i, t) in reg.types().enumerate() {
        if t.name.starts_with("hsc.") && !sched.iter().any(|(_, j, _)| *j == i) {
            let ch = format!("SYNTH_{}", t.name.trim_start_matches("hsc.").to_uppercase());
            sched.push((ch, i, 1000));
        }
    }
    let mut rng = Rng::new(seed);
    let mut buf = Vec::with_capacity(4096);
    let mut ms: u64 = 0;
    while w.bytes_written() < size_bytes {
        let mut recv = START_US + ms as i64 * 1000 + 60;
        for (ch, idx, period) in &sched {
            let (idx, period) = (*idx, *period);
            if ms % period != 0 {
                continue;
            }
            let utime = START_US + ms as i64 * 1000;
            let var_len = 20 + (rng.next_u64() % 11) as i64;
            let mut f = Fill {
                rng: &mut rng,
                utime,
                counter: (ms / period) as i64,
                var_len,
            };
            buf.clear();
            encode(reg, idx, &mut f, &mut buf);
            // Received a little after the send time, in order.
            recv += 1 + (rng.next_u64() % 30) as i64;
            w.write_event(recv, ch, &buf)?;
        }
        ms += 1;
    }
    w.flush()?;
    Ok((w.events_written(), w.bytes_written()))
}

/// `hsc-log synth`: writes the synthetic session.
pub fn run(args: &SynthArgs) -> anyhow::Result<ExitCode> {
    let reg = Registry::hsc()?;
    let size = (args.size_mb * 1024.0 * 1024.0) as u64;
    let (events, bytes) = write_session(&reg, &args.out, size, args.seed)?;
    println!(
        "{}",
        serde_json::json!({"file": args.out.display().to_string(), "events": events, "bytes": bytes})
    );
    Ok(ExitCode::SUCCESS)
}
