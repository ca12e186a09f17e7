//! Track builders: TOML segments, CSV trajectories, JOAN trajectories (to be filled in).
