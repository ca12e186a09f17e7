//! `hsc-replay` (issue 14): session bundles re-executed offline.
//!
//! - `verify BUNDLE`: would this build of hscd have published exactly the same? The loop is
//!   re-run tick by tick on the bundle's config and seed with the journalled inputs at their
//!   ticks ([`hsc_daemon::replay`]) and every published message compared field by field.
//! - `counterfactual BUNDLE… --condition fixed|adaptive --set NAME=VALUE --sweep NAME=V1,V2`:
//!   the same input under another condition or setting, written as a bundle of the same shape
//!   with the metrics side by side; many in parallel over the cores.
//! - `compare A B`: two bundles' outputs message by message, bookkeeping aside (a
//!   counterfactual against the real session it should equal).
//!
//! Module map:
//! - [`session`]: a bundle loaded for replay (manifest checked complete, inputs matched to
//!   the journal, recorded outputs, epoch, window).
//! - [`exec`]: the re-execution (and the changed trial commands of a counterfactual).
//! - [`clips`]: the hard clip's counters carried into a mid-session start (calibrated).
//! - [`playback`]: a hardware session's driver set: each tick's recorded encoder and grip.
//! - [`compare`]: field-by-field comparison, what is left out and why.
//! - [`verify`]: `verify`'s replay, comparison and report.
//! - [`counterfactual`]: variants, the counterfactual bundle, the metrics table, the parallel
//!   runner.
//! - [`world`]: a driving trial's world (hsc-drive's link) re-run in process beside the loop,
//!   for a driving counterfactual.
//! - [`rehearsal`]: a real-time driving trial re-planned as its lockstep rehearsal (its
//!   counterfactual's run).
//! - [`cli`]: the command line.

#![warn(missing_docs)]

pub mod cli;
pub mod clips;
pub mod compare;
pub mod counterfactual;
pub mod exec;
pub mod playback;
pub mod rehearsal;
pub mod session;
pub mod verify;
pub mod world;

pub use hsc_tools::bundle;

use std::collections::BTreeMap;

use compare::{Comparison, Policy, Stream};

/// The recorded outputs of two sessions compared message by message from each one's first
/// tick to its last, ticks, stamps, seqs and trial ids aside ([`Policy::Aligned`]).
pub fn compare_sessions(a: &session::Session, b: &session::Session) -> Comparison {
    let streams = |s: &session::Session| {
        let (f, t) = (
            i64::try_from(s.first_tick()).unwrap_or(i64::MAX),
            i64::try_from(s.last_tick()).unwrap_or(i64::MAX),
        );
        s.outputs
            .iter()
            .map(|(ch, v)| {
                let st: Stream = v
                    .iter()
                    .filter(|m| (f..=t).contains(&m.tick))
                    .map(|m| (m.tick, m.data.clone()))
                    .collect();
                (*ch, st)
            })
            .collect::<BTreeMap<_, _>>()
    };
    compare::compare(&streams(a), &streams(b), Policy::Aligned)
}
