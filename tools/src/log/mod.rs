//! `hsc-log`: sessions on disk.
