//! `hil`: the launcher (and every node process), built inside the end-to-end test
//! package so that the tests can start it.

fn main() -> std::process::ExitCode {
    launch::cli::main(std::env::args_os())
}
