//! Our server side of the exchange: official `server.c`'s channels, counts, reset rule and
//! replies. Optionally ([`ServerOptions::check_requests`]) it also checks every request against
//! the fill rule and fails on the first wrong field, so a client's encoding is checked too; the
//! official server does not look at requests, and the official Java client's requests do not
//! follow the rules (`ranges` all zero, list items' `i16 = -100k`), so it is off by default.

use std::io::Write;

use anyhow::{Context, Result, bail};
use lcm::{Lcm, SubscribeOptions};

use crate::suite::{self, TestType};
use crate::{lcmtest, lcmtest2};

/// Options of a server run.
#[derive(Debug, Clone, Copy)]
pub struct ServerOptions {
    /// Check each request against `fill(count)` (the iteration the client is at) and stop on
    /// the first wrong field. Off (the binary's default): answer whatever decodes, as official
    /// `server.c` does.
    pub check_requests: bool,
}

/// How a server run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// A message on `TEST_QUIT` arrived.
    Quit,
    /// A request was wrong (undecodable, or a field off its fill rule).
    Failed(String),
}

/// What [`answer`] made of one request that reached it (bus errors are its `Err`).
#[derive(Debug, Clone, PartialEq, Eq)]
enum Verdict {
    /// Replied to and counted.
    Answered,
    /// Wrong (undecodable, out of the run's count, or a field off its fill rule): why.
    Wrong(String),
}

/// Requests answered so far, per typed test (in [`suite::TYPE_TESTS`] order), and echoes.
#[derive(Debug, Default)]
struct Counts {
    types: [u32; 5],
    echoes: u64,
    runs: u64,
}

/// Serves until a message on `TEST_QUIT`. Prints `READY` once subscribed, a line when a client
/// run starts (the count reset), a line whenever a test reaches the official iteration count,
/// and a summary at quit. Bus errors are `Err`; a wrong request is `Ok(Outcome::Failed)`.
pub fn run(lcm: &Lcm, opts: ServerOptions, out: &mut dyn Write) -> Result<Outcome> {
    let type_channels: Vec<String> = suite::TYPE_TESTS
        .iter()
        .map(|(name, _)| format!("test_{name}"))
        .collect();
    let mut channels = vec![
        suite::QUIT_CHANNEL.to_owned(),
        suite::ECHO_CHANNEL.to_owned(),
    ];
    channels.extend(type_channels.iter().cloned());
    let pattern = channels.join("|");
    // One queue for every channel keeps arrival order, which the counts depend on.
    let sub = lcm
        .subscribe(&pattern, SubscribeOptions::unlimited())
        .context("subscribing to the test channels")?;
    writeln!(out, "READY")?;
    out.flush()?;
    let mut counts = Counts::default();
    loop {
        let msg = sub.recv_blocking()?;
        let answered = match msg.channel.as_str() {
            suite::QUIT_CHANNEL => {
                let per_type: Vec<String> = suite::TYPE_TESTS
                    .iter()
                    .zip(counts.types)
                    .map(|((name, _), n)| format!("{name}={n}"))
                    .collect();
                writeln!(
                    out,
                    "quit: {} client runs, echo={} {}",
                    counts.runs,
                    counts.echoes,
                    per_type.join(" ")
                )?;
                out.flush()?;
                return Ok(Outcome::Quit);
            }
            suite::ECHO_CHANNEL => {
                lcm.publish(suite::ECHO_REPLY_CHANNEL, &msg.data)
                    .context("publishing on TEST_ECHO_REPLY")?;
                counts.echoes += 1;
                if counts.echoes % u64::from(suite::ECHO_ITERATIONS) == 0 {
                    writeln!(out, "{:<32} : {} echoes", "echo", counts.echoes)?;
                }
                continue;
            }
            other => {
                let data = &msg.data;
                let c = &mut counts;
                match type_channels.iter().position(|t| t == other) {
                    Some(0) => answer::<lcmtest::primitives_t>(lcm, data, 0, c, opts, out)?,
                    Some(1) => answer::<lcmtest::primitives_list_t>(lcm, data, 1, c, opts, out)?,
                    Some(2) => answer::<lcmtest::node_t>(lcm, data, 2, c, opts, out)?,
                    Some(3) => answer::<lcmtest::multidim_array_t>(lcm, data, 3, c, opts, out)?,
                    Some(4) => answer::<lcmtest2::cross_package_t>(lcm, data, 4, c, opts, out)?,
                    _ => bail!("message on {other:?}, which the subscription does not match"),
                }
            }
        };
        if let Verdict::Wrong(reason) = answered {
            writeln!(out, "FAILED: {reason}")?;
            out.flush()?;
            return Ok(Outcome::Failed(reason));
        }
        out.flush()?;
    }
}

/// Answers one request of test `index`: decode, reset the counts if it starts a run, check it
/// against `fill(count)` (if asked), reply `fill(count + 1)`, count it.
fn answer<T: TestType>(
    lcm: &Lcm,
    data: &[u8],
    index: usize,
    counts: &mut Counts,
    opts: ServerOptions,
    out: &mut dyn Write,
) -> Result<Verdict> {
    let request = match T::decode(data) {
        Ok(m) => m,
        Err(e) => {
            return Ok(Verdict::Wrong(format!(
                "{}: request of {} bytes on {} does not decode: {e}",
                T::TYPE_NAME,
                data.len(),
                T::request_channel()
            )));
        }
    };
    if request.resets_counts() {
        counts.types = [0; 5];
        counts.runs += 1;
        writeln!(
            out,
            "client run {} started ({} with i64 = 0: counts reset)",
            counts.runs,
            T::TYPE_NAME
        )?;
    }
    let count = counts.types[index];
    let iteration = i32::try_from(count).context("request count")?;
    if opts.check_requests {
        if count >= T::ITERATIONS {
            return Ok(Verdict::Wrong(format!(
                "{}: request {} on {}, but a client run sends {} (no primitives_t with i64 = 0 \
                 started a new run)",
                T::TYPE_NAME,
                count + 1,
                T::request_channel(),
                T::ITERATIONS
            )));
        }
        if let Err(m) = request.check(iteration) {
            return Ok(Verdict::Wrong(format!(
                "{} request at iteration {count}: {m}",
                T::TYPE_NAME
            )));
        }
    }
    let reply_channel = T::reply_channel();
    lcm.publish_message(&reply_channel, &T::fill(iteration + 1))
        .with_context(|| format!("publishing on {reply_channel}"))?;
    counts.types[index] = count + 1;
    if count + 1 == T::ITERATIONS {
        let checked = if opts.check_requests {
            "every request field checked"
        } else {
            "requests not checked"
        };
        writeln!(
            out,
            "{:<32} : {} requests answered ({checked})",
            T::request_channel(),
            T::ITERATIONS
        )?;
    }
    Ok(Verdict::Answered)
}
