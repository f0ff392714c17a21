//! `hil-pd-law`: the pd-law example's executable (`examples/pd-law/src/main.rs`, the
//! launcher with `pd_law::PdLaw` in the servo), built inside the end-to-end test package
//! so that its tests can start it.

fn main() -> std::process::ExitCode {
    launch::cli::main_with_law(
        std::env::args_os(),
        launch::law::ServoLaw::of::<pd_law::PdLaw>(),
    )
}
