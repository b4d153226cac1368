//! The `sketchface` binary: the command line on the shipped plugins.

fn main() -> std::process::ExitCode {
    sketchface_cli::main_with(sketchface::App::default())
}
