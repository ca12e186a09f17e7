//! The one integration-test binary of hsc-tests (one binary links once; see ripgrep's layout).
//!
//! Conformance against the official LCM 1.5.3 peers (`HSC_LCM_*` variables, see `support`):
//! every test that needs a peer panics when it is missing, and every multicast test panics
//! outside the private network namespace (`HSC_NETNS=1`).

mod fingerprints;
// Some helpers serve only the modules that need an official peer of one kind.
#[allow(dead_code)]
mod support;
