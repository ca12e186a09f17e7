//! `hsc-view` (work in progress).

fn main() {}
