//! Clean stops on SIGINT and SIGTERM (through `signal-hook`). The first signal asks the run to
//! stop: a command at a point where it can stop cleanly (between frames of `loops`, `stream`,
//! `keyframes`) finishes the frames in flight, saves its map and writes its outputs for what
//! it processed, and the process exits with 128 + the signal (130 for SIGINT, 143 for
//! SIGTERM). Before such a point (reading and describing the frames, when nothing has been
//! processed and no file written), the first signal ends the run at once with one line on
//! stderr and the same code. A second signal always ends the process at once (`_exit`, from
//! the signal handler itself): every file this program writes is replaced atomically or
//! appended as a checksummed segment, so an abort leaves the previous complete version.

use signal_hook::consts::{SIGINT, SIGTERM};
use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::Mutex;

/// The first signal received (0: none).
static SIGNAL: AtomicI32 = AtomicI32::new(0);
/// Set by the first signal: a second one ends the process from the handler.
static ARMED: AtomicBool = AtomicBool::new(false);
/// Whether the running command stops cleanly at the first signal (else it ends at once).
static GRACEFUL: AtomicBool = AtomicBool::new(false);
/// What to do on the first signal in graceful mode, besides raising the flag (wake a
/// blocked reader).
type Waker = Box<dyn Fn() + Send>;
static WAKER: Mutex<Option<Waker>> = Mutex::new(None);
/// The line printed when a signal ends the run before any frame was processed.
static NOTE: Mutex<String> = Mutex::new(String::new());

/// The exit code of a run ended by `signal`: 128 + its number.
pub fn exit_code(signal: i32) -> u8 {
    u8::try_from(128 + signal).unwrap_or(1)
}

/// The signal's name, for messages.
pub fn name(signal: i32) -> &'static str {
    match signal {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}

/// Installs the handlers for SIGINT and SIGTERM. Until [`graceful`] is called, a signal ends
/// the run at once (with the note of [`before_processing`]).
pub fn install() -> std::io::Result<()> {
    for signal in [SIGINT, SIGTERM] {
        // The order matters: the shutdown reads the flag before the next action arms it.
        signal_hook::flag::register_conditional_shutdown(
            signal,
            i32::from(exit_code(signal)),
            &ARMED,
        )?;
        signal_hook::flag::register(signal, &ARMED)?;
    }
    let mut signals = signal_hook::iterator::Signals::new([SIGINT, SIGTERM])?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            for signal in signals.forever() {
                on_first_signal(signal);
            }
        })?;
    Ok(())
}

/// Runs on the watcher thread (not in the handler) for every signal the handler let through,
/// that is the first one.
fn on_first_signal(signal: i32) {
    let _ = SIGNAL.compare_exchange(0, signal, Ordering::SeqCst, Ordering::SeqCst);
    if GRACEFUL.load(Ordering::SeqCst) {
        eprintln!(
            "l1place: {}: stopping after the frames in flight (a second signal aborts at once)",
            name(signal)
        );
        if let Ok(waker) = WAKER.lock() {
            if let Some(wake) = waker.as_ref() {
                wake();
            }
        }
    } else {
        let note = NOTE.lock().map(|n| n.clone()).unwrap_or_default();
        let note = if note.is_empty() {
            "interrupted".to_string()
        } else {
            note
        };
        eprintln!("l1place: {}: {note}", name(signal));
        signal_hook::low_level::exit(i32::from(exit_code(signal)));
    }
}

/// Sets the line a signal prints while the run cannot yet stop cleanly (it then ends at once).
pub fn before_processing(note: impl Into<String>) {
    GRACEFUL.store(false, Ordering::SeqCst);
    if let Ok(mut slot) = NOTE.lock() {
        *slot = note.into();
    }
}

/// From now on the first signal only asks the run to stop ([`requested`]); a signal that came
/// earlier in a race is then honoured at the next check.
pub fn graceful() {
    GRACEFUL.store(true, Ordering::SeqCst);
}

/// Calls `wake` on the first signal in graceful mode (e.g. to wake a loop blocked on input).
pub fn on_signal(wake: impl Fn() + Send + 'static) {
    if let Ok(mut slot) = WAKER.lock() {
        *slot = Some(Box::new(wake));
    }
}

/// The signal that asked the run to stop, if one did.
pub fn requested() -> Option<i32> {
    match SIGNAL.load(Ordering::SeqCst) {
        0 => None,
        signal => Some(signal),
    }
}
