//! The `stepwise` command line: parse, build, call the library, write outputs.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
