//! `dsa-shim`: the seeded UDP fault proxy between a bridge and a DSP board (see
//! [`bridge_link::shim`]).

fn main() -> std::process::ExitCode {
    bridge_link::shim::main(std::env::args_os())
}
