//! The command line: its arguments, the commands, their progress events and reports, and the exit status (0, 1 for a failure, 2 for bad input).

mod args;
mod commands;
mod compare;
mod events;
mod pieces;
mod render;
mod report;
mod signals;

use args::{Cli, Command};
use clap::Parser;
use events::Events;
use gpurt::errln;
use std::process::ExitCode;

/// Parses the command line, runs the command and reports a failure (with its `--progress
/// jsonl` error event) as its exit status.
pub fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            if e.use_stderr() {
                Events::from_argv().error(e.exit_code(), &e.kind().to_string());
            }
            e.exit()
        }
    };
    // Decided before anything runs: every failure of a `--progress jsonl` render gets its error
    // event, a missing scene or a bad environment variable included.
    let events = Events::of(&cli.command);
    let result = match gpurt::env::check() {
        Err(e) => Err(gpurt::Error::from(e).into()),
        Ok(()) => run(cli.command, events),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            let message = describe(&e);
            errln!("error: {message}");
            let input = e.downcast_ref::<gpurt::Error>().is_some_and(gpurt::Error::is_input_error);
            let code = if input { 2 } else { 1 };
            events.error(i32::from(code), &message);
            ExitCode::from(code)
        }
    }
}

/// The error and its causes, each once: a message that already says its cause (most of gpurt's
/// do: "out.png: No space left on device") is not followed by it again, as `{:#}` would.
fn describe(e: &anyhow::Error) -> String {
    let mut text = e.to_string();
    for cause in e.chain().skip(1) {
        let cause = cause.to_string();
        if !text.contains(&cause) {
            text = format!("{text}: {cause}");
        }
    }
    text
}

fn run(command: Command, events: Events) -> anyhow::Result<()> {
    match command {
        Command::Render(args) => render::render(args, events),
        Command::Info => commands::info(),
        Command::Compare(args) => compare::compare(args, events),
        Command::Bench(args) => commands::bench(args),
        Command::Watch(args) => commands::watch(args, events),
        Command::View(args) => commands::view(args),
        Command::Warm(args) => commands::warm(args),
        Command::Assemble(args) => pieces::assemble(args),
        Command::Merge(args) => pieces::merge(args),
    }
}
