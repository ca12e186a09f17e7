//! Experimenter CLIs: hsc-sim, hsc-intent, hsc-log, hsc-trial, hsc-spy.
