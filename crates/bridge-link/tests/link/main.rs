//! bridge-link's integration tests: one binary, a module per concern, every socket on
//! 127.0.0.1 with a port the kernel picks.

mod alloc;
mod cli;
mod linktest;
mod pin;
mod rig;
mod shim;
