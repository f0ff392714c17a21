//! The board over loopback UDP, driven by a scripted host built from bridge-link's
//! `Endpoint` and dsa-protocol: one test binary, a module per concern; `no_alloc` installs
//! the binary's counting allocator, which counts only the threads it marks.

mod cli;
mod lockstep;
mod no_alloc;
mod pinning;
mod realtime;
mod refusals;
mod rig;
mod safety;
mod wrap;
