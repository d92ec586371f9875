//! kerf-link: kerf-link: the checked serial protocol that streams samples to a motion board, and the board backend.
