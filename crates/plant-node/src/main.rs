//! `plant-node`: command-line front end of the emulated dual-stage drive (see
//! [`plant_node::cli`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    plant_node::cli::main(std::env::args_os())
}
