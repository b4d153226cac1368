//! The studio's `sketchface`: every command, with the studio's plugins.

fn main() -> std::process::ExitCode {
    sketchface_cli::main_with(studio_plugin::app())
}
