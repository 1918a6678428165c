//! Stop signals: a render or watch stopped by SIGINT or SIGTERM leaves no temporary file and exits 128 + the signal.

use super::events::Events;
use gpurt::errln;

/// On SIGINT or SIGTERM: remove any temporary output not yet renamed into place and exit with
/// the conventional 128 + signal number (130, 143), so schedulers can tell a stop from a failure.
pub(crate) fn exit_cleanly_on_signals(events: Events) {
    exit_cleanly_on(&[signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM], events);
}

/// `exit_cleanly_on_signals` for `signals` only (watch: its Ctrl-C handler stops it between
/// renders, so only SIGTERM exits at once).
pub(crate) fn exit_cleanly_on(signals: &[i32], events: Events) {
    use signal_hook::consts::SIGTERM;
    match signal_hook::iterator::Signals::new(signals) {
        Ok(mut signals) => {
            std::thread::spawn(move || {
                let mut late = false;
                for sig in signals.forever() {
                    // A first stop after the last outputs are renamed into place comes too late:
                    // the command finishes with its own exit status. A second one stops it (the
                    // handler stays, or the signal would be ignored from here on).
                    let guard = gpurt::image_io::COMMITS.stop();
                    if guard.is_none() && !late {
                        late = true;
                        continue;
                    }
                    let _no_renames = guard;
                    gpurt::image_io::remove_pending_temp_files();
                    let name = if sig == SIGTERM { "SIGTERM" } else { "SIGINT" };
                    events.error(128 + sig, &format!("stopped by {name}"));
                    std::process::exit(128 + sig);
                }
            });
        }
        Err(e) => errln!("warning: cannot handle stop signals ({e}); a stop may leave a temporary file"),
    }
}
