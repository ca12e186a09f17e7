//! Fixtures shared by the modules: the tool packages' common ones (crate `hsc-testkit`).

pub use hsc_testkit::{bus_url, check, default_signals, hscd_bin, require_netns, serial};
