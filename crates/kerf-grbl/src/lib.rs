//! kerf-grbl: grbl 1.1 protocol: realtime bytes, responses, status reports, character counting; the grbl board backend.
