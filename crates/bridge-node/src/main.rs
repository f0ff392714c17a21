//! `bridge-node`: the DSP bridge's command line (see [`bridge_node`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    bridge_node::main(std::env::args_os())
}
