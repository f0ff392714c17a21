//! Integration tests of the metrics, one module per concern. Every oracle is a closed
//! form or an independent computation written here; every tolerance is argued where it
//! is used.

mod common;
mod errors;
mod pes;
mod psd;
mod runout;
mod seek;
