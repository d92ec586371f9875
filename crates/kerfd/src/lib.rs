//! kerfd: kerfd: the daemon that speaks grbl 1.1 over TCP and drives one machine.
