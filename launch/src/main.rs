//! `launch`: runs the servo against the emulated drive (see [`launch::cli`]).

fn main() -> std::process::ExitCode {
    launch::cli::main(std::env::args_os())
}
