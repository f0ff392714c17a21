//! `pd-law`: the whole launcher with [`pd_law::PdLaw`] in the servo. Every command of
//! `launch` works (`pd-law run SCENARIO`, `pd-law faults`, …); see the crate's README.

fn main() -> std::process::ExitCode {
    launch::cli::main_with_law(
        std::env::args_os(),
        launch::law::ServoLaw::of::<pd_law::PdLaw>(),
    )
}
