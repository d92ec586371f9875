//! kerf-rt: The realtime loop and its backends: one sample per period, lock-free feed, counters, operator controls.
