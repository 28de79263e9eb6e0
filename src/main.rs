//! `bmtl-tui` — the command line of bmtl. Everything the binary owns (flags, their mapping
//! to the library's settings, exit codes) is in [`cli`]; the work is in the `bmtl` library.

mod cli;

fn main() -> std::process::ExitCode {
    cli::run()
}
