//! hsc-view's integration tests: one binary, the fixtures in `support`, the browser client in
//! `cdp`. Everything runs against `hsc-view` fed by `hsc-drive` and `hscd` (simulated set)
//! over LCM, in the private network namespace scripts/test makes (HSC_NETNS=1), with Debian's
//! headless chromium driven over the DevTools protocol. Pages are served on 127.0.0.1 only.
//!
//! - `pages`: both pages load without console errors and connect; the driver's lane markings
//!   (symmetric on the lane centre, moving right with the vehicle offset left) and an
//!   obstacle ahead; the experimenter's map puts the vehicle where HSC_VEHICLE_STATE says;
//!   the frame counters advance; E-stop refused without the token and taken with it (hscd
//!   in ESTOP); the screenshots (target/hsc-view-screenshots/, and docs/ with
//!   HSC_VIEW_UPDATE_DOCS=1).
//! - `hardening`: malformed, oversized and unauthenticated requests get a 4xx and a log line,
//!   never a panic, while the bus side keeps its rates; a stalled client and a frozen tab do
//!   not make hsc-view buffer.

mod bench;
mod cdp;
mod hardening;
mod pages;
mod support;
