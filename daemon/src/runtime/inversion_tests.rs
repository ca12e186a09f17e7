//! The loop never waits for another thread's progress on its queues (RELIABILITY.md, finding 3).
//!
//! What made the loop wait — an `ArrayQueue` producer paused between claiming a slot and
//! writing it — has no counterpart in `spsc.rs`: a push or pop is one wait-free operation on
//! indices the other end only reads, so a producer cannot be paused "mid-push" in a way a
//! consumer sees. What can be paused is a thread holding its end; the tests hold every end the
//! bus side owns and show the loop ticking on. The pinned test re-creates the conditions of the
//! inversion (one CPU, a SCHED_OTHER producer pushing 8 KB items flat out, the consumer at
//! SCHED_FIFO when that is granted) and bounds the consumer's worst take; the ignored one is
//! the same harness on `ArrayQueue`, the reproduction of the bug.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Barrier};
use std::time::{Duration, Instant};

use hsc_drivers::SimRig;
use hsc_lcmtypes::hsc::event_t;

use super::core::LoopCore;
use super::io::{CommandKind, IntentSample, Latest, LoopCommand, MAX_PREVIEW, Shared, Spsc};

fn core() -> (LoopCore<SimRig>, Arc<Shared>) {
    super::test_core::sim_core(100_000)
}

fn intent(seq: i64) -> IntentSample {
    IntentSample {
        seq,
        utime: 0,
        recv_utime: 0,
        preview_start_utime: 0,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: 1,
        angles_rad: [0.0; MAX_PREVIEW],
        z_h: None,
    }
}

/// Every end the bus side owns is held for 100 ms, as if each of its threads were preempted
/// inside an operation: the loop's ticks go on at their normal cost, take the intents and the
/// command queued before, and push their outputs.
#[test]
fn the_loop_ticks_on_while_every_bus_end_is_held_for_100_ms() {
    let (mut core, shared) = core();
    assert!(shared.inputs.automation.force_push(intent(5)).is_none());
    assert!(shared.inputs.human.force_push(intent(6)).is_none());
    let ping = LoopCommand {
        seq: 9,
        command: 7,
        verdict: Ok(CommandKind::Ping),
        params: None,
        controller: None,
        recv_utime: 0,
        utime: 0,
    };
    assert!(shared.inputs.commands.push(ping).is_ok());

    let (held, released) = (Barrier::new(2), AtomicBool::new(false));
    let (ticks, worst) = std::thread::scope(|s| {
        s.spawn(|| {
            let i = &shared.inputs;
            let o = &shared.outputs;
            let guards = (
                i.human.hold_writer(),
                i.automation.hold_writer(),
                i.commands.hold_producer(),
                i.retired.hold_consumer(),
                o.wheel.hold_consumer(),
                o.events.hold_consumer(),
                o.status.hold_consumer(),
                o.authority.hold_consumer(),
                o.applied.hold_consumer(),
            );
            held.wait();
            std::thread::sleep(Duration::from_millis(100));
            drop(guards);
            released.store(true, Ordering::Release);
        });
        held.wait();
        let (mut tick, mut worst) = (0u64, Duration::ZERO);
        while !released.load(Ordering::Acquire) {
            let t = Instant::now();
            core.tick(tick, tick * 1_000_000, tick * 1_000_000);
            worst = worst.max(t.elapsed());
            tick += 1;
        }
        (tick, worst)
    });
    // One tick is well under a millisecond in a debug build; waiting for a held end would
    // have made the first one last the whole 100 ms.
    assert!(ticks >= 10, "only {ticks} ticks in 100 ms");
    assert!(worst < Duration::from_millis(50), "a tick took {worst:?}");
    assert_eq!(core.intents.automation().map(|m| m.seq), Some(5));
    assert_eq!(core.intents.human().map(|m| m.seq), Some(6));
    let events: Vec<_> = std::iter::from_fn(|| shared.outputs.events.pop()).collect();
    assert!(
        events
            .iter()
            .any(|e| e.cmd_seq == 9 && e.kind == event_t::KIND_COMMAND_ACCEPTED),
        "the PING was not answered while the bus was stalled"
    );
    let wheel = std::iter::from_fn(|| shared.outputs.wheel.pop()).count() as u64;
    assert_eq!(wheel, ticks, "every tick's wheel state pushed");
    // (Statuses, one per 10 ticks, overflow their 64 slots here: nobody publishes them.)
    let d = shared.outputs.drops.snapshot();
    assert_eq!((d.wheel, d.events, d.applied), (0, 0, 0));
    assert_eq!(
        shared.loop_busy(),
        0,
        "the loop's own ends were never contended"
    );
}

// --- One CPU, a SCHED_OTHER producer, a (SCHED_FIFO if granted) consumer ------------------

/// An 8 KB item, like an `IntentSample`.
type Item = [u64; 1000];

/// The first CPU this thread may run on.
fn first_cpu() -> Option<usize> {
    // SAFETY: cpu_set_t is plain data; sched_getaffinity writes at most its size.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        if libc::sched_getaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &mut set) != 0 {
            return None;
        }
        (0..libc::CPU_SETSIZE as usize).find(|&c| libc::CPU_ISSET(c, &set))
    }
}

/// Pins the calling thread to `cpu`.
fn pin_to(cpu: usize) -> bool {
    // SAFETY: as above; pid 0 is the calling thread.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) == 0
    }
}

/// SCHED_FIFO at a low RT priority for the calling thread, if permitted.
fn try_fifo() -> bool {
    let param = libc::sched_param { sched_priority: 10 };
    // SAFETY: plain FFI on the calling thread with a valid sched_param.
    unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) == 0 }
}

#[derive(Debug)]
struct Race {
    pinned: bool,
    fifo: bool,
    worst_take: Duration,
    taken: u64,
    pushed: u64,
}

/// A producer thread calls `push` flat out while a consumer thread, every 1 ms for `rounds`
/// rounds, calls `take` and times it; both pinned to one CPU, the consumer at SCHED_FIFO if
/// granted (the conditions of finding 3).
fn race(rounds: u32, push: impl Fn(u64) + Sync, take: impl Fn() -> u64 + Sync) -> Race {
    let cpu = first_cpu();
    let stop = AtomicBool::new(false);
    let started = Barrier::new(2);
    std::thread::scope(|s| {
        let producer = s.spawn(|| {
            let pinned = cpu.is_some_and(pin_to);
            started.wait();
            let mut i = 0;
            while !stop.load(Ordering::Relaxed) {
                push(i);
                i += 1;
            }
            (pinned, i)
        });
        let consumer = s.spawn(|| {
            let pinned = cpu.is_some_and(pin_to);
            let fifo = try_fifo();
            started.wait();
            let (mut worst, mut taken) = (Duration::ZERO, 0);
            for _ in 0..rounds {
                std::thread::sleep(Duration::from_millis(1));
                let t = Instant::now();
                taken += take();
                worst = worst.max(t.elapsed());
            }
            stop.store(true, Ordering::Relaxed);
            (pinned, fifo, worst, taken)
        });
        let (c_pinned, fifo, worst_take, taken) = consumer
            .join()
            .unwrap_or_else(|_| panic!("consumer panicked"));
        let (p_pinned, pushed) = producer
            .join()
            .unwrap_or_else(|_| panic!("producer panicked"));
        Race {
            pinned: c_pinned && p_pinned,
            fifo,
            worst_take,
            taken,
            pushed,
        }
    })
}

fn untorn(v: &Item) -> bool {
    v.iter().all(|&x| x == v[0])
}

#[test]
fn a_fifo_consumer_on_the_producers_cpu_never_waits_for_it() {
    let latest = Latest::<Item>::new();
    let ring = Spsc::<Item>::to_loop(4);
    let r = race(
        300,
        |i| {
            let _ = latest.force_push([i; 1000]);
            let _ = ring.push([i; 1000]);
        },
        || {
            let mut n = 0;
            if let Some(v) = latest.pop() {
                assert!(untorn(&v), "torn intent");
                n += 1;
            }
            while let Some(v) = ring.pop() {
                assert!(untorn(&v), "torn item");
                n += 1;
            }
            n
        },
    );
    let variant = match (r.pinned, r.fifo) {
        (true, true) => "pinned to one CPU, consumer SCHED_FIFO: worst take bounded",
        (true, false) => "pinned, SCHED_FIFO refused: structural check only",
        _ => "not pinned: structural check only",
    };
    println!("inversion test variant: {variant}; {r:?}");
    assert!(r.taken > 0 && r.pushed > 0, "no progress: {r:?}");
    if r.pinned && r.fifo {
        // ArrayQueue under the same conditions: 2 s (the ignored test below).
        assert!(
            r.worst_take < Duration::from_millis(20),
            "a take waited {:?}",
            r.worst_take
        );
    }
    // Structural, in every variant: with the producer's ends held (a producer stopped inside
    // its operation), the consumer still returns at once with what was published before.
    let _ = latest.force_push([2; 1000]);
    while ring.pop().is_some() {}
    assert!(ring.push([3; 1000]).is_ok());
    let (w, p) = (latest.hold_writer(), ring.hold_producer());
    let t = Instant::now();
    let (a, b) = (latest.pop(), ring.pop());
    let took = t.elapsed();
    drop((w, p));
    assert_eq!((a.map(|v| v[0]), b.map(|v| v[0])), (Some(2), Some(3)));
    assert!(took < Duration::from_millis(20), "took {took:?}");
}

/// The bug, reproduced: the same race on `crossbeam_queue::ArrayQueue` (what the loop's queues
/// were). Pinned with a FIFO consumer, a take can last seconds (4.0 s in 300 rounds on the
/// development VM, against 65 µs for the test above). Ignored: it monopolises a CPU
/// for that long; run it by hand (`-- --ignored --nocapture`) to see the numbers.
#[test]
#[ignore = "reproduces the priority inversion; seconds of a CPU spinning at SCHED_FIFO"]
fn array_queue_reproduction_of_the_inversion() {
    let q = crossbeam_queue::ArrayQueue::<Item>::new(4);
    let r = race(
        100,
        |i| {
            let _ = q.force_push([i; 1000]);
        },
        || std::iter::from_fn(|| q.pop()).count() as u64,
    );
    println!("ArrayQueue: {r:?}");
    if r.pinned && r.fifo {
        assert!(
            r.worst_take > Duration::from_millis(20),
            "no inversion seen"
        );
    }
}
