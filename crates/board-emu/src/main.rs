//! `board-emu`: the emulated DSP board of the bridge (see [`board_emu::cli`]).

fn main() -> std::process::ExitCode {
    board_emu::cli::main(std::env::args_os())
}
