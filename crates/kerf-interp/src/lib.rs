//! kerf-interp: Interpolators: the next curve parameter for a step length (first-, second-order Taylor, Yeh & Hsu speed-controlled, exact chord).
