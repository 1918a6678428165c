//! Progress events of `render --progress jsonl`: one JSON object per line on stdout, decided once from the command line and passed to whatever reports.

use super::args::{Command, ProgressArg};
use std::io::Write;
use std::path::Path;

/// Where progress and failures go besides the human messages on stderr: JSON lines on stdout
/// (`--progress jsonl`) or nowhere else.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Events {
    jsonl: bool,
}

impl Events {
    /// The events `command` asks for.
    pub(crate) fn of(command: &Command) -> Events {
        Events { jsonl: matches!(command, Command::Render(a) if a.progress == ProgressArg::Jsonl) }
    }

    /// The events a command line that did not parse asks for, from its words: a farm reading
    /// JSON lines learns of a bad command line too.
    pub(crate) fn from_argv() -> Events {
        let argv: Vec<String> = std::env::args().collect();
        let jsonl =
            argv.windows(2).any(|w| w[0] == "--progress" && w[1] == "jsonl") || argv.iter().any(|a| a == "--progress=jsonl");
        Events { jsonl }
    }

    pub(crate) fn jsonl(self) -> bool {
        self.jsonl
    }

    /// One line on stdout, flushed at once (a farm's log follows it live).
    fn emit(self, value: serde_json::Value) {
        if self.jsonl {
            let mut out = std::io::stdout().lock();
            let _ = writeln!(out, "{value}");
            let _ = out.flush();
        }
    }

    pub(crate) fn error(self, exit_code: i32, message: &str) {
        self.emit(serde_json::json!({"event": "error", "exit_code": exit_code, "message": message}));
    }

    pub(crate) fn skipped(self, output: &Path) {
        self.emit(serde_json::json!({"event": "skipped", "output": output.to_string_lossy(), "reason": "an output with this stamp and region exists"}));
    }

    pub(crate) fn started(self, output: &Path, meta: &gpurt::tiles::TileInfo, settings: &gpurt::scene::RenderSettings) {
        let r = meta.region;
        self.emit(serde_json::json!({
            "event": "started", "output": output.to_string_lossy(), "region": [r.x0, r.y0, r.x1, r.y1],
            "width": settings.width, "height": settings.height, "samples": settings.samples, "stamp": meta.stamp,
        }));
    }

    pub(crate) fn progress(self, done: u32, total: u32) {
        self.emit(serde_json::json!({"event": "progress", "done": done, "total": total}));
    }

    pub(crate) fn done(self, output: &Path, sha256: &str, seconds: f64) {
        self.emit(serde_json::json!({"event": "done", "output": output.to_string_lossy(), "sha256": sha256, "seconds": seconds}));
    }
}
