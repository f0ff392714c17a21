//! The board over loopback UDP, driven by a scripted host built from bridge-link's
//! `Endpoint` and dsa-protocol: one binary, a module per concern.

mod cli;
mod lockstep;
mod pinning;
mod realtime;
mod refusals;
mod rig;
mod safety;
mod wrap;
