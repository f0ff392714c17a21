//! `servo-node`: the dual-stage servo controller as a 40 kHz iceoryx2 node (see
//! [`servo_node::cli`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    servo_node::cli::main(std::env::args_os())
}
