//! Motor, encoder and grip-force driver traits with simulated and hardware sets.
