//! Integration tests of the servo-node controller library, one module per concern.

mod common;

mod config;
mod estimator;
mod gains;
mod loops;
mod modes;
