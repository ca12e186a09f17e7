//! The bus tools: hsc-intent, hsc-log, hsc-trial, hsc-spy, over shared library modules (the
//! schema decoder, session bundles). The offline simulator is the package `hsc-sim`
//! (tools/sim), the rig tools (hsc-bridge-emu, hsc-calibrate) `hsc-rig-tools` (tools/rig), the
//! figures `hsc-figures` (tools/figures).
//!
//! Module map:
//! - [`cli`]: the shape every tool shares (`--lcm-url`, `-v`/`-q` → tracing, exit codes, the
//!   thin-main helper): the `hsc-cli` crate, re-exported.
//! - [`intent`]: `hsc-intent`, scripted human and automation intents onto the bus (scripts,
//!   previews, real-time or lockstep pacing, dry run).
//! - [`log`]: `hsc-log`, sessions on disk (record, info, export, play, manifests).
//! - [`schema`]: the runtime schema-driven LCM decoder (`.lcm` text → registry → `Value`),
//!   shared by `hsc-log` and `hsc-spy`.
//! - [`spy`]: `hsc-spy`, lcm-spy style live monitoring (per-channel statistics, TUI, `--once
//!   --json`, the official lcm-spy launcher).
//! - [`bundle`]: session bundles (`bundle.json`: log, input journal, config, seeds, versions),
//!   written by hsc-trial and `hsc-log record --bundle`, read by `hsc-replay`.
//! - [`trial`]: `hsc-trial`, the experiment's protocol against hscd (counterbalancing, safety
//!   envelope, logs, metrics, resume) and its report.

#![warn(missing_docs)]

pub mod bundle;
pub use hsc_cli as cli;
pub mod intent;
pub mod log;
pub mod schema;
pub mod spy;
pub mod trial;
