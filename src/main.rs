//! The `rbcflow` command line: parse the arguments and hand them to the subcommand's module
//! in [`cli`].

mod cli;

use clap::Parser;
use cli::{Cli, Command, EXIT_INPUT};
use std::process::ExitCode;

fn main() -> ExitCode {
    // A closed pipe on stdout (`rbcflow bench | head -3`) ends the process quietly, as it
    // does any Unix filter, instead of a panic with a backtrace at the next print.
    #[cfg(target_os = "linux")]
    // SAFETY: set once, first thing, before any thread starts; SIG_DFL is a valid handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { EXIT_INPUT } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match cli.command {
        Command::Run(a) => cli::run::cmd_run(a),
        Command::Info(a) => cli::info::cmd_info(a),
        Command::Bench(a) => cli::bench::cmd_bench(a),
        Command::Shape(a) => cli::shape::cmd_shape(a),
        Command::Sweep(a) => cli::sweep::cmd_sweep(a),
        Command::Resume(a) => cli::resume::cmd_resume(a),
        Command::Compare(a) => cli::compare::cmd_compare(a),
    }
}
