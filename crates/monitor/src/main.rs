//! `monitor`: records a hardware-in-the-loop servo run and draws its plots. The logic
//! lives in the library ([`monitor::cli`]).

use std::process::ExitCode;

fn main() -> ExitCode {
    monitor::cli::main(std::env::args_os())
}
