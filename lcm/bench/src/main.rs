//! `lcm-bench`: round-trip latency and loss-free throughput of the native LCM runtime.
//!
//! Same modes, options and output lines as the liblcm peer `tests/peers/c/lcm_bench_c.c`, so
//! `scripts/bench-lcm` can run both and compare them line for line (see `lcm/README.md`):
//! - `pong`  echoes every message on `--in` (PING) unchanged on `--out` (PONG), until killed;
//! - `ping`  sends `--count` messages of `--size` bytes one at a time, each after the previous
//!   echo came back, and prints RTT percentiles in µs plus one JSON line;
//! - `flood` publishes `--size`-byte messages from one handle to a second handle in the same
//!   process and finds the highest loss-free rate (or measures one `--rate`).

use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard, PoisonError};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail, ensure};
use clap::{Args, Parser, Subcommand, ValueEnum};
use lcm::{HandlerSubscription, Lcm, SubscribeOptions, Subscription};

#[derive(Debug, Parser)]
#[command(
    name = "lcm-bench",
    version,
    about = "LCM latency and throughput benchmark",
    after_help = "Exit codes: 0 success, 1 runtime failure (bus, lost round trips, a wrong-size \
                  echo), 2 usage error (a flag or its value, a URL lcm refuses)."
)]
struct Cli {
    /// Provider URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0).
    #[arg(long = "lcm-url", visible_alias = "url", global = true)]
    lcm_url: Option<String>,
    #[command(subcommand)]
    mode: Mode,
}

#[derive(Debug, Subcommand)]
enum Mode {
    /// Echo every message on --in back on --out, until killed.
    Pong {
        #[arg(long = "in", default_value = "PING")]
        input: String,
        #[arg(long = "out", default_value = "PONG")]
        output: String,
        /// Echo from a handler on the receive thread, or from a thread reading a queue.
        #[arg(long, value_enum, default_value_t = Via::Handler)]
        via: Via,
    },
    /// Measure round trips through a running `pong`.
    Ping(PingArgs),
    /// Find the highest loss-free publish rate between two handles of this process.
    Flood(FloodArgs),
}

/// How the benchmark consumes messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Via {
    /// `Lcm::subscribe_fn`: runs on the receive thread (lowest latency).
    Handler,
    /// `Lcm::subscribe` + `recv_timeout` on the caller's thread.
    Queue,
}

impl Via {
    fn name(self) -> &'static str {
        match self {
            Via::Handler => "handler",
            Via::Queue => "queue",
        }
    }
}

#[derive(Debug, Args)]
struct PingArgs {
    /// Consume echoes in a receive-thread handler or from a queue.
    #[arg(long, value_enum, default_value_t = Via::Handler)]
    via: Via,
    #[arg(long = "in", default_value = "PONG")]
    input: String,
    #[arg(long = "out", default_value = "PING")]
    output: String,
    /// Message size in bytes (>= 8: a u64 sequence number, then padding).
    #[arg(long, default_value_t = 100)]
    size: usize,
    /// Measured round trips.
    #[arg(long, default_value_t = 10_000)]
    count: usize,
    /// Round trips before measuring (their timeouts are not counted: pong may still be starting).
    #[arg(long, default_value_t = 100)]
    warmup: usize,
    /// A reply later than this is a lost round trip; the exchange is then repeated.
    #[arg(long, default_value_t = 1000)]
    timeout_ms: u64,
    /// Give up after this many lost round trips (as the C peer does).
    #[arg(long, default_value_t = 50)]
    max_lost: u64,
    /// Give up if the first echo has not come back after this long.
    #[arg(long, default_value_t = 10)]
    connect_timeout_s: u64,
}

#[derive(Debug, Args)]
struct FloodArgs {
    /// Count in a receive-thread handler, or on a thread draining a queue (see --queue).
    #[arg(long, value_enum, default_value_t = Via::Handler)]
    via: Via,
    #[arg(long, default_value_t = 100)]
    size: usize,
    /// Length of one trial in seconds.
    #[arg(long, visible_alias = "duration", default_value_t = 0.5)]
    seconds: f64,
    /// Measure only this rate (messages/s) instead of searching.
    #[arg(long)]
    rate: Option<f64>,
    /// With --via queue: queue capacity (0 = unlimited, as the C peer sets it; liblcm: 30).
    #[arg(long, default_value_t = 0)]
    queue: usize,
    #[arg(long, default_value = "FLOOD")]
    channel: String,
}

/// A flag value the benchmark cannot use (exit 2, like clap's own usage errors).
#[derive(Debug)]
struct Usage(String);

impl std::fmt::Display for Usage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Usage {}

/// `Err(Usage(message))` unless `ok`.
fn usage(ok: bool, message: &str) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Usage(message.to_owned()).into())
    }
}

/// The workspace's exit-code table (`hsc_cli::Exit`): 2 for a bad flag value (a URL `lcm`
/// refuses, a size or rate out of range), 1 for everything that went wrong while running.
fn exit_code(e: &anyhow::Error) -> u8 {
    let bad_flag = e.chain().any(|c| {
        c.is::<Usage>()
            || c.is::<lcm::UrlError>()
            || matches!(c.downcast_ref::<lcm::Error>(), Some(lcm::Error::Url(_)))
    });
    if bad_flag { 2 } else { 1 }
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("lcm-bench: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

fn run() -> Result<ExitCode> {
    let cli = Cli::parse();
    let open = || -> Result<Lcm> {
        match &cli.lcm_url {
            Some(url) => Lcm::new(url).with_context(|| format!("opening {url}")),
            None => Lcm::from_env().context("opening $LCM_DEFAULT_URL"),
        }
    };
    match &cli.mode {
        Mode::Pong { input, output, via } => pong(&open()?, input, output, *via),
        Mode::Ping(args) => ping(&open()?, args),
        Mode::Flood(args) => flood(open()?, open()?, args),
    }
}

/// A subscription to exactly `channel` (not a pattern).
fn subscribe_exact(lcm: &Lcm, channel: &str, queue: usize) -> Result<Subscription> {
    let opts = SubscribeOptions {
        queue_capacity: queue,
        ..SubscribeOptions::default()
    };
    lcm.subscribe(&regex::escape(channel), opts)
        .with_context(|| format!("subscribing to {channel}"))
}

// ---- pong ---------------------------------------------------------------------------------------

fn pong(lcm: &Lcm, input: &str, output: &str, via: Via) -> Result<ExitCode> {
    match via {
        Via::Handler => {
            // Echo straight from the receive thread: no hand-off to another thread.
            let tx = lcm.clone();
            let out = output.to_owned();
            let _guard = lcm
                .subscribe_fn(&regex::escape(input), move |m| {
                    if let Err(e) = tx.publish(&out, m.data) {
                        eprintln!("lcm-bench pong: publishing on {out}: {e}");
                    }
                })
                .with_context(|| format!("subscribing to {input}"))?;
            println!("READY");
            loop {
                std::thread::park();
            }
        }
        Via::Queue => {
            let sub = subscribe_exact(lcm, input, 0)?;
            println!("READY");
            loop {
                let m = sub.recv_blocking().context("handle closed")?;
                lcm.publish(output, &m.data)
                    .with_context(|| format!("publishing on {output}"))?;
            }
        }
    }
}

// ---- ping ---------------------------------------------------------------------------------------

/// `sorted[round(p * (n - 1))]` in µs, the C peer's definition.
fn percentile_us(sorted: &[Duration], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let idx = ((p * (sorted.len() - 1) as f64) + 0.5) as usize;
    sorted[idx.min(sorted.len() - 1)].as_secs_f64() * 1e6
}

/// The bookkeeping of one ping run, shared by both receive paths.
#[derive(Debug)]
struct PingRun {
    payload: Vec<u8>,
    /// Sequence number of the exchange in flight; a fresh one per attempt, so a late echo of a
    /// lost attempt is never mistaken for the current one.
    seq: u64,
    t0: Instant,
    done: usize,
    warmup: usize,
    total: usize,
    rtts: Vec<Duration>,
    bad_size: u64,
    lost: u64,
    error: Option<String>,
}

impl PingRun {
    fn new(a: &PingArgs) -> Self {
        Self {
            payload: (0..a.size).map(|i| (i * 7 % 251) as u8).collect(),
            seq: 0,
            t0: Instant::now(),
            done: 0,
            warmup: a.warmup,
            total: a.warmup + a.count,
            rtts: Vec::with_capacity(a.count),
            bad_size: 0,
            lost: 0,
            error: None,
        }
    }

    /// Starts the next attempt; returns the bytes to publish.
    fn next_message(&mut self) -> &[u8] {
        self.seq += 1;
        self.payload[..8].copy_from_slice(&self.seq.to_be_bytes());
        self.t0 = Instant::now();
        &self.payload
    }

    /// Records an echo received at `now`; false if it is not the one in flight.
    fn on_echo(&mut self, data: &[u8], now: Instant) -> bool {
        if data.get(..8) != Some(&self.seq.to_be_bytes()[..]) {
            return false;
        }
        if data.len() != self.payload.len() {
            self.bad_size += 1;
        }
        if self.done >= self.warmup {
            self.rtts.push(now - self.t0);
        }
        self.done += 1;
        true
    }

    fn finished(&self) -> bool {
        self.done >= self.total
    }

    /// The attempt in flight got no echo in time.
    fn on_timeout(&mut self, a: &PingArgs, started: Instant) -> Result<()> {
        if self.done >= self.warmup {
            self.lost += 1;
            ensure!(
                self.lost <= a.max_lost,
                "{} round trips lost (timeout {} ms)",
                self.lost,
                a.timeout_ms
            );
        } else {
            ensure!(
                started.elapsed() <= Duration::from_secs(a.connect_timeout_s),
                "no echo on {} within {} s: is `lcm-bench pong` running on the same URL?",
                a.input,
                a.connect_timeout_s
            );
        }
        Ok(())
    }
}

fn ping(lcm: &Lcm, a: &PingArgs) -> Result<ExitCode> {
    usage(
        a.size >= 8,
        "--size must be at least 8 (the sequence number)",
    )?;
    usage(a.count > 0, "--count must be positive")?;
    let run = match a.via {
        Via::Handler => ping_via_handler(lcm, a)?,
        Via::Queue => ping_via_queue(lcm, a)?,
    };
    let (mut rtts, lost, bad_size) = (run.rtts, run.lost, run.bad_size);
    rtts.sort_unstable();
    let p = |q| percentile_us(&rtts, q);
    let (p50, p90, p99, p999) = (p(0.50), p(0.90), p(0.99), p(0.999));
    let max = p(1.0);
    let mean = rtts.iter().map(Duration::as_secs_f64).sum::<f64>() * 1e6 / rtts.len() as f64;
    let via = a.via.name();
    println!(
        "ping size={} count={} rtt_us p50={p50:.1} p90={p90:.1} p99={p99:.1} p99.9={p999:.1} max={max:.1} lost={lost}",
        a.size, a.count
    );
    println!(
        "{{\"impl\":\"rust\",\"mode\":\"ping\",\"via\":\"{via}\",\"size\":{},\"count\":{},\"p50_us\":{p50:.1},\"p90_us\":{p90:.1},\"p99_us\":{p99:.1},\"p999_us\":{p999:.1},\"max_us\":{max:.1},\"mean_us\":{mean:.1},\"lost\":{lost},\"bad_size\":{bad_size}}}",
        a.size, a.count
    );
    Ok(if bad_size > 0 {
        ExitCode::FAILURE
    } else {
        ExitCode::SUCCESS
    })
}

/// The caller's thread publishes and waits on a queued subscription (two thread hops per echo:
/// receive thread → this thread).
fn ping_via_queue(lcm: &Lcm, a: &PingArgs) -> Result<PingRun> {
    let sub = subscribe_exact(lcm, &a.input, 0)?;
    let timeout = Duration::from_millis(a.timeout_ms);
    let mut run = PingRun::new(a);
    let started = Instant::now();
    while !run.finished() {
        lcm.publish(&a.output, run.next_message())
            .with_context(|| format!("publishing on {}", a.output))?;
        let deadline = run.t0 + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match sub.recv_timeout(left).context("handle closed")? {
                Some(m) if run.on_echo(&m.data, Instant::now()) => break,
                Some(_) => {} // stale echo of a lost attempt
                None => {
                    run.on_timeout(a, started)?;
                    break;
                }
            }
        }
    }
    Ok(run)
}

fn lock(m: &Mutex<PingRun>) -> MutexGuard<'_, PingRun> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

/// The receive thread itself records each echo and sends the next ping; this thread only
/// watches for timeouts (one thread hop fewer per echo than the queue path).
fn ping_via_handler(lcm: &Lcm, a: &PingArgs) -> Result<PingRun> {
    let shared = Arc::new((Mutex::new(PingRun::new(a)), Condvar::new()));
    let (s2, tx, out) = (Arc::clone(&shared), lcm.clone(), a.output.clone());
    let guard = lcm
        .subscribe_fn(&regex::escape(&a.input), move |m| {
            let now = Instant::now();
            let (mutex, done) = &*s2;
            let mut run = lock(mutex);
            if !run.on_echo(m.data, now) || run.finished() {
                done.notify_all();
                return;
            }
            if let Err(e) = tx.publish(&out, run.next_message()) {
                run.error = Some(format!("publishing on {out}: {e}"));
                done.notify_all();
            }
        })
        .with_context(|| format!("subscribing to {}", a.input))?;
    let (mutex, done) = &*shared;
    let timeout = Duration::from_millis(a.timeout_ms);
    let started = Instant::now();
    let mut run = lock(mutex);
    lcm.publish(&a.output, run.next_message())
        .with_context(|| format!("publishing on {}", a.output))?;
    while !run.finished() {
        if let Some(e) = run.error.take() {
            bail!(e);
        }
        let seq = run.seq;
        run = done
            .wait_timeout(run, timeout)
            .unwrap_or_else(PoisonError::into_inner)
            .0;
        if run.finished() || run.seq != seq || run.error.is_some() {
            continue;
        }
        // No progress for a whole timeout: this attempt is lost; send a fresh one.
        run.on_timeout(a, started)?;
        lcm.publish(&a.output, run.next_message())
            .with_context(|| format!("publishing on {}", a.output))?;
    }
    drop(run);
    // The handler holds a clone of the handle; dropping the guard releases it.
    drop(guard);
    let run = std::mem::replace(&mut *lock(mutex), PingRun::new(a));
    Ok(run)
}

// ---- flood --------------------------------------------------------------------------------------

/// The receiving side of a flood: a thread draining one subscription and counting.
struct Sink {
    received: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    thread: Option<std::thread::JoinHandle<()>>,
    _handler: Option<HandlerSubscription>,
}

impl Sink {
    /// Counts in a handler on the receive thread.
    fn handler(rx: &Lcm, channel: &str) -> Result<Self> {
        let received = Arc::new(AtomicU64::new(0));
        let r = Arc::clone(&received);
        let guard = rx
            .subscribe_fn(&regex::escape(channel), move |_| {
                r.fetch_add(1, Ordering::Relaxed);
            })
            .with_context(|| format!("subscribing to {channel}"))?;
        Ok(Self {
            received,
            stop: Arc::new(AtomicBool::new(false)),
            thread: None,
            _handler: Some(guard),
        })
    }

    /// Counts on a thread draining a queued subscription.
    fn queue(sub: Subscription) -> Self {
        let received = Arc::new(AtomicU64::new(0));
        let stop = Arc::new(AtomicBool::new(false));
        let (r, s) = (Arc::clone(&received), Arc::clone(&stop));
        let thread = std::thread::spawn(move || {
            while !s.load(Ordering::Relaxed) {
                match sub.recv_timeout(Duration::from_millis(50)) {
                    Ok(Some(_)) => {
                        r.fetch_add(1, Ordering::Relaxed);
                    }
                    Ok(None) => {}
                    Err(_) => break,
                }
            }
        });
        Self {
            received,
            stop,
            thread: Some(thread),
            _handler: None,
        }
    }

    fn count(&self) -> u64 {
        self.received.load(Ordering::Relaxed)
    }

    /// Waits until nothing new arrived for 200 ms (as the C peer does).
    fn settle(&self) -> u64 {
        let mut last = self.count();
        loop {
            std::thread::sleep(Duration::from_millis(200));
            let now = self.count();
            if now == last {
                return now;
            }
            last = now;
        }
    }
}

impl Drop for Sink {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One flood trial.
#[derive(Debug, Clone, Copy)]
struct Trial {
    sent: u64,
    received: u64,
    /// Rate the sender actually achieved (below the target when publishing itself is the limit).
    achieved_hz: f64,
}

impl Trial {
    fn loss_free(&self) -> bool {
        self.received >= self.sent
    }
    /// The sender could not keep the target rate: going higher measures nothing new.
    fn sender_bound(&self, rate_hz: f64) -> bool {
        self.achieved_hz < 0.9 * rate_hz
    }
}

/// Publishes `n` messages paced at `rate_hz` (busy-waiting to each due time, as the C peer does)
/// and counts what the sink received.
fn flood_trial(
    tx: &Lcm,
    sink: &Sink,
    channel: &str,
    payload: &mut [u8],
    rate_hz: f64,
    n: u64,
) -> Result<Trial> {
    let before = sink.count();
    let period = 1.0 / rate_hz;
    let start = Instant::now();
    for i in 0..n {
        let due = start + Duration::from_secs_f64(i as f64 * period);
        while Instant::now() < due {
            std::hint::spin_loop();
        }
        let k = payload.len().min(8);
        payload[..k].copy_from_slice(&i.to_be_bytes()[..k]);
        tx.publish(channel, payload)
            .with_context(|| format!("publishing on {channel}"))?;
    }
    // Time to the last publish, i.e. n - 1 periods at the target rate.
    let elapsed = start.elapsed().as_secs_f64();
    let achieved_hz = if n > 1 && elapsed > 0.0 {
        ((n - 1) as f64 / elapsed).min(rate_hz)
    } else {
        rate_hz
    };
    Ok(Trial {
        sent: n,
        received: sink.settle() - before,
        achieved_hz,
    })
}

/// Extra attempts at a rate whose trial was sender-bound before the search accepts that.
const SENDER_BOUND_RETRIES: usize = 2;

fn flood(tx: Lcm, rx: Lcm, a: &FloodArgs) -> Result<ExitCode> {
    usage(a.seconds > 0.0, "--seconds must be positive")?;
    let sink = match a.via {
        Via::Handler => Sink::handler(&rx, &a.channel)?,
        Via::Queue => Sink::queue(subscribe_exact(&rx, &a.channel, a.queue)?),
    };
    let mut payload = vec![0u8; a.size];
    let trial = |rate: f64, payload: &mut [u8]| -> Result<Trial> {
        let n = ((rate * a.seconds) as u64).max(1);
        let t = flood_trial(&tx, &sink, &a.channel, payload, rate, n)?;
        eprintln!(
            "flood rate={rate:.0} achieved={:.0} sent={} received={}",
            t.achieved_hz, t.sent, t.received
        );
        Ok(t)
    };
    // On a shared machine one preemption of the publishing thread makes a trial sender-bound,
    // which would end the search far below what the sender can do: retry such a trial (a loss in
    // a retry counts as a loss).
    let searched = |rate: f64, payload: &mut [u8]| -> Result<Trial> {
        let mut t = trial(rate, payload)?;
        for _ in 0..SENDER_BOUND_RETRIES {
            if !t.loss_free() || !t.sender_bound(rate) {
                break;
            }
            t = trial(rate, payload)?;
        }
        Ok(t)
    };
    let via = a.via.name();
    if let Some(rate) = a.rate {
        usage(rate > 0.0, "--rate must be positive")?;
        let t = trial(rate, &mut payload)?;
        let lost = t.sent.saturating_sub(t.received);
        println!(
            "flood size={} rate_hz={rate:.0} achieved_hz={:.0} sent={} received={} lost={lost}",
            a.size, t.achieved_hz, t.sent, t.received
        );
        println!(
            "{{\"impl\":\"rust\",\"mode\":\"flood_rate\",\"via\":\"{via}\",\"size\":{},\"rate_hz\":{rate:.0},\"achieved_hz\":{:.0},\"sent\":{},\"received\":{},\"lost\":{lost},\"queue_capacity\":{}}}",
            a.size, t.achieved_hz, t.sent, t.received, a.queue
        );
        return Ok(ExitCode::SUCCESS);
    }
    // The C peer's search: double from 10 kHz until a trial loses a message, then bisect 6 times.
    // We credit a passing trial with the rate the sender achieved, and stop once the sender is
    // the bottleneck, so a rate is never reported that was not actually sent.
    let (mut good, mut bad, mut good_sent, mut sender_bound) = (0.0f64, 0.0f64, 0u64, false);
    let mut rate = 10_000.0;
    while rate <= 4e6 {
        let t = searched(rate, &mut payload)?;
        if !t.loss_free() {
            bad = rate;
            break;
        }
        (good, good_sent) = (t.achieved_hz, t.sent);
        if t.sender_bound(rate) {
            sender_bound = true;
            break;
        }
        rate *= 2.0;
    }
    if bad > 0.0 && good > 0.0 {
        for _ in 0..6 {
            let mid = (good + bad) / 2.0;
            let t = searched(mid, &mut payload)?;
            if !t.loss_free() {
                bad = mid;
            } else {
                (good, good_sent) = (good.max(t.achieved_hz), t.sent);
                if t.sender_bound(mid) {
                    sender_bound = true;
                    break;
                }
            }
        }
    }
    let s = rx.stats();
    println!(
        "flood size={} loss_free_rate_hz={good:.0}{}",
        a.size,
        if sender_bound { " (sender-bound)" } else { "" }
    );
    println!(
        "{{\"impl\":\"rust\",\"mode\":\"flood\",\"via\":\"{via}\",\"size\":{},\"loss_free_rate_hz\":{good:.0},\"sent\":{good_sent},\"sender_bound\":{sender_bound},\"queue_capacity\":{},\"rx_received\":{},\"rx_dropped\":{},\"recv_buf_bytes\":{}}}",
        a.size,
        a.queue,
        s.received,
        s.dropped,
        rx.recv_buffer_bytes().unwrap_or(0)
    );
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_match_the_c_peer() {
        let v: Vec<Duration> = (1..=1000).map(Duration::from_micros).collect();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
        assert!(close(percentile_us(&v, 0.5), 501.0));
        assert!(close(percentile_us(&v, 0.999), 999.0));
        assert!(close(percentile_us(&v, 1.0), 1000.0));
        assert!(percentile_us(&[], 0.5).is_nan());
    }

    #[test]
    fn cli_matches_the_c_peer_options() {
        Cli::try_parse_from([
            "lcm-bench",
            "ping",
            "--size",
            "200",
            "--count",
            "5",
            "--warmup",
            "1",
        ])
        .unwrap();
        Cli::try_parse_from(["lcm-bench", "pong", "--in", "PING", "--out", "PONG"]).unwrap();
        Cli::try_parse_from(["lcm-bench", "flood", "--size", "100", "--seconds", "0.2"]).unwrap();
        let c = Cli::try_parse_from([
            "lcm-bench",
            "flood",
            "--url",
            "memq://",
            "--rate",
            "1000",
            "--duration",
            "1",
        ])
        .unwrap();
        assert_eq!(c.lcm_url.as_deref(), Some("memq://"));
    }
}
