//! kerf-plan: Feed planner: look-ahead, per-axis velocity/acceleration/jerk limits, chord and corner tolerance, jerk-limited tangential profile.
