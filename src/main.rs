//! The `dsmc` command line (its parsing and dispatch live in the library: [`dsmc::command`]).
use std::process::ExitCode;
fn main() -> ExitCode {
    dsmc::command::main()
}
