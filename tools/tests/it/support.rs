//! Fixtures shared by the modules: the tool packages' common ones (crate `hsc-testkit`, which
//! hsc-rig-tools' tests use too), under the names the modules use.

pub use hsc_testkit::{bus_url, check, default_signals, hscd_bin, require_netns, serial};
