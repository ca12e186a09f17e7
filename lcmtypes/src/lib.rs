//! The hsc-rig LCM message types, generated from lcmtypes/hsc/*.lcm.
