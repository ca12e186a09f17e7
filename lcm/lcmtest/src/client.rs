//! Our client side of the exchange: the official clients' tests, in their order, with their
//! iteration counts and timeout, every reply field checked.

use std::io::Write;
use std::time::Duration;

use anyhow::{Context, Result};
use lcm::{Lcm, SubscribeOptions};

use crate::suite::{self, TestType};
use crate::{lcmtest, lcmtest2};

/// How a client run ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Outcome {
    /// Every test passed.
    Passed,
    /// The first failure: which test, which iteration, what was wrong.
    Failed(Failure),
}

/// The first thing that went wrong in a client run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Failure {
    /// `echo` or the channel stem, e.g. `test_lcmtest_node_t`.
    pub test: String,
    /// The iteration (0-based) whose reply was missing or wrong.
    pub iteration: u32,
    /// What was wrong, naming the type and field with expected and actual values.
    pub reason: String,
}

/// Options of a client run.
#[derive(Debug, Clone)]
pub struct ClientOptions {
    /// Wait for each reply (official: [`suite::REPLY_TIMEOUT`]).
    pub timeout: Duration,
    /// Seed of the echo payloads (the official clients seed from the clock).
    pub seed: u64,
}

/// One test: the number of iterations it passed, or its failure.
type Step = fn(&Lcm, &ClientOptions) -> Result<Result<u32, Failure>>;

/// Runs every test against whatever server listens on `lcm`'s bus; writes one line per test
/// (`<test> : PASSED (<n> iterations)` or `... : FAILED at iteration <i>: <reason>`) and a last
/// line `all tests passed` on success. Bus errors are `Err`; a wrong or missing reply is
/// `Ok(Outcome::Failed)`.
pub fn run(lcm: &Lcm, opts: &ClientOptions, out: &mut dyn Write) -> Result<Outcome> {
    let steps: [Step; 6] = [
        echo_test,
        type_test::<lcmtest::primitives_t>,
        type_test::<lcmtest::primitives_list_t>,
        type_test::<lcmtest::node_t>,
        type_test::<lcmtest::multidim_array_t>,
        type_test::<lcmtest2::cross_package_t>,
    ];
    let names = std::iter::once("echo".to_owned()).chain(
        suite::TYPE_TESTS
            .iter()
            .map(|(name, _)| format!("test_{name}")),
    );
    for (step, name) in steps.iter().zip(names) {
        match step(lcm, opts)? {
            Ok(iterations) => {
                writeln!(out, "{name:<32} : PASSED ({iterations} iterations)")?;
            }
            Err(f) => {
                writeln!(
                    out,
                    "{:<32} : FAILED at iteration {}: {}",
                    f.test, f.iteration, f.reason
                )?;
                out.flush()?;
                return Ok(Outcome::Failed(f));
            }
        }
        out.flush()?;
    }
    writeln!(out, "all tests passed")?;
    out.flush()?;
    Ok(Outcome::Passed)
}

/// The payload generator of the echo test: xorshift64*, seeded by the caller.
#[derive(Debug)]
struct Xorshift(u64);

impl Xorshift {
    fn next(&mut self) -> u64 {
        let mut x = self.0;
        x ^= x >> 12;
        x ^= x << 25;
        x ^= x >> 27;
        self.0 = x;
        x.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
}

fn echo_test(lcm: &Lcm, opts: &ClientOptions) -> Result<Result<u32, Failure>> {
    let sub = lcm
        .subscribe(suite::ECHO_REPLY_CHANNEL, SubscribeOptions::unlimited())
        .context("subscribing to TEST_ECHO_REPLY")?;
    // xorshift must not start at 0.
    let mut rng = Xorshift(opts.seed | 1);
    let span = (suite::ECHO_MAX_LEN - suite::ECHO_MIN_LEN) as u64;
    for iteration in 0..suite::ECHO_ITERATIONS {
        let len = suite::ECHO_MIN_LEN + usize::try_from(rng.next() % span).unwrap_or(0);
        let data: Vec<u8> = (0..len).map(|_| (rng.next() >> 56) as u8).collect();
        lcm.publish(suite::ECHO_CHANNEL, &data)
            .context("publishing on TEST_ECHO")?;
        let fail = |reason: String| {
            Ok(Err(Failure {
                test: "echo".into(),
                iteration,
                reason,
            }))
        };
        let Some(reply) = sub.recv_timeout(opts.timeout)? else {
            return fail(format!(
                "no reply on {} within {} ms",
                suite::ECHO_REPLY_CHANNEL,
                opts.timeout.as_millis()
            ));
        };
        if reply.data != data {
            let at = reply
                .data
                .iter()
                .zip(&data)
                .position(|(a, b)| a != b)
                .unwrap_or(reply.data.len().min(data.len()));
            return fail(format!(
                "echo of {} bytes came back as {} bytes, first difference at byte {at} \
                 (expected {:?}, actual {:?})",
                data.len(),
                reply.data.len(),
                data.get(at),
                reply.data.get(at)
            ));
        }
    }
    Ok(Ok(suite::ECHO_ITERATIONS))
}

fn type_test<T: TestType>(lcm: &Lcm, opts: &ClientOptions) -> Result<Result<u32, Failure>> {
    let reply_channel = T::reply_channel();
    let request_channel = T::request_channel();
    let sub = lcm
        .subscribe(&reply_channel, SubscribeOptions::unlimited())
        .with_context(|| format!("subscribing to {reply_channel}"))?;
    for iteration in 0..T::ITERATIONS {
        let n = i32::try_from(iteration).context("iteration count")?;
        lcm.publish_message(&request_channel, &T::fill(n))
            .with_context(|| format!("publishing on {request_channel}"))?;
        let fail = |reason: String| {
            Ok(Err(Failure {
                test: request_channel.clone(),
                iteration,
                reason,
            }))
        };
        let Some(reply) = sub.recv_timeout(opts.timeout)? else {
            return fail(format!(
                "no reply on {reply_channel} within {} ms",
                opts.timeout.as_millis()
            ));
        };
        let msg = match T::decode(&reply.data) {
            Ok(m) => m,
            Err(e) => {
                return fail(format!(
                    "{}: reply of {} bytes does not decode: {e}",
                    T::TYPE_NAME,
                    reply.data.len()
                ));
            }
        };
        if let Err(m) = msg.check(n + 1) {
            return fail(format!("{} (reply for {}): {m}", T::TYPE_NAME, n + 1));
        }
    }
    Ok(Ok(T::ITERATIONS))
}
