//! hscd: the rig daemon.
