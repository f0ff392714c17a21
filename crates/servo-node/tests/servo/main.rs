//! Integration tests of the servo-node controller library, one module per concern.

mod common;

mod config;
mod delay;
mod estimator;
mod gains;
mod loops;
mod modes;
