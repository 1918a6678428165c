//! Printing that never panics: stdout or stderr may be closed (`2>&-`) or a pipe whose reader left (`gpurt compare a b | head -1`).

use std::io::Write;

/// Writes to stdout; a closed stream or a reader that left (EPIPE) is ignored, so the command
/// finishes its work and keeps its exit code, as other command-line tools do.
pub fn out(args: std::fmt::Arguments, newline: bool) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_fmt(args);
    if newline {
        let _ = out.write_all(b"\n");
    }
}

/// Writes to stderr, ignoring a closed stream like `out`.
pub fn err(args: std::fmt::Arguments, newline: bool) {
    let mut err = std::io::stderr().lock();
    let _ = err.write_fmt(args);
    if newline {
        let _ = err.write_all(b"\n");
    }
}

/// A path for a message: control characters (a newline, an escape sequence that would recolour
/// the terminal) escaped as Rust writes them (`\n`, `\u{1b}`), the rest as `Path::display`.
pub fn shown(path: &std::path::Path) -> String {
    escaped(&path.display().to_string())
}

/// `s` with its control characters escaped (see `shown`).
pub fn escaped(s: &str) -> String {
    s.chars().fold(String::with_capacity(s.len()), |mut out, c| {
        if c.is_control() {
            out.extend(c.escape_debug());
        } else {
            out.push(c);
        }
        out
    })
}

/// `println!` that never panics (`console::out`).
#[macro_export]
macro_rules! outln {
    ($($t:tt)*) => { $crate::console::out(format_args!($($t)*), true) };
}

/// `eprintln!` that never panics (`console::err`).
#[macro_export]
macro_rules! errln {
    ($($t:tt)*) => { $crate::console::err(format_args!($($t)*), true) };
}

/// `eprint!` that never panics (`console::err`).
#[macro_export]
macro_rules! errs {
    ($($t:tt)*) => { $crate::console::err(format_args!($($t)*), false) };
}
