//! The persistent place map: a loop detector's [`MapState`] with the descriptor spec, one id per
//! stored frame and the parameters that produced it, in a versioned, checksummed binary file
//! that is written atomically and read without trusting a single byte of it.
//!
//! Layout (all integers little-endian; `str` is a `u32` byte length followed by UTF-8):
//!
//! | offset | size | field |
//! |---|---|---|
//! | 0 | 8 | magic `L1PLMAP\0` |
//! | 8 | 4 | format version `u32` ([`FORMAT_VERSION`]) |
//! | 12 | 8 | total file length in bytes, checksum included (`u64`) |
//! | 20 | 4 + s | descriptor spec (`str`, e.g. `thumb:8x6`) |
//! | … | 8 × 5 | dimension n, frames processed, first frame, columns m, pending p (`u64`) |
//! | … | Σ(4 + len) | m + p frame ids (`str` each): columns first, then pending, oldest first |
//! | … | 4 + j | the settings that produced the map (`str`, JSON of `LoopSettings`) |
//! | … | 8·n·(m + p) | payload: the m columns (column-major), then the p pending descriptors, `f64` |
//! | … | 8 + Σ | (version ≥ 2) evidence history: count h (`u64`), then h sparse vectors |
//! | … | 8 + 8·e | (version ≥ 3) explained shares of the history's frames: count e (`u64`), then e `f64` |
//! | … | 8 + Σ | (version ≥ 4) frame sources: count s ≤ frames (`u64`), then s sources (frame k's is entry k) |
//! | … | Σ | (version ≥ 5) the chain of hypotheses |
//! | … | 8 + 8·b + 8·n·a | (version ≥ 6) blocks of atoms: count b (0, or m + p: columns then pending), the b block sizes (`u64`), then the a atoms (`f64`) |
//! | … | 8 + 8·l | (version ≥ 7) the run's τ limits so far, in order: count l (`u64`), then l `f64` |
//! | end − 4 | 4 | CRC-32 (IEEE) of every byte before it |
//!
//! A sparse vector is its length, its count of non-zeros k (`u64` each) and k pairs of index
//! (`u64`) and value (`f64`). A source ([`FrameSource`](crate::datasets::FrameSource)) is a tag byte: 0 unknown, 1 content
//! (`str` path, `u64` hash), 2 caller id (`str`); frames past the stored list are unknown.
//!
//! **Append segments.** Behind that base, [`MapAppender`] adds what changed since the last save
//! without rewriting the file: each segment is the magic `L1PLSEG\0`, a body length (`u64`),
//! the body — frames, first frame, new columns c, new ids k, pending p, history h (`u64` each),
//! the k new ids, the c new columns, then the p pending descriptors and h history vectors that
//! replace the previous ones, (version ≥ 3) the explained shares as in the base, (version ≥
//! 4) the sources of the frames since the last save, as in the base, (version ≥ 5) the chain,
//! (version ≥ 6) the blocks of atoms of the new columns and then of the pending frames
//! (these replace the stored pending blocks) and (version ≥ 7) the run's τ limits since the
//! last save, as in the base (they follow the stored ones) — and a CRC-32 of the segment. A file of an older version is never appended to: its first save rewrites it whole. A segment cut short by a crash
//! (its stated length runs past the end of the file) was never committed and is ignored; the
//! next writer truncates it. Anything else after the base is an error. A full save
//! ([`PlaceMap::save`]) writes the base alone again.
//!
//! Reading checks, in order: the magic, the version, the stored length against the file's
//! length ([`MapError::Truncated`] / [`MapError::TrailingData`]), the checksum over the whole
//! file (so a flipped byte anywhere after the version is a [`MapError::ChecksumMismatch`]), and
//! only then parses, comparing every claimed size with the bytes that remain before allocating
//! ([`MapError::TooLarge`]). The payload is written with one bulk write and read with one read
//! straight into the final `f64` buffer, so a loaded map costs its raw descriptor bytes plus
//! the ids.
//!
//! **One writer per map.** [`MapLock`] is an advisory lock on a sidecar file `.NAME.lock`
//! beside the map, holding the holder's PID; a second writer is refused at once
//! ([`MapError::Locked`]) and a crashed holder's lock is released by the operating system.
//! Every successful save removes the temporaries `.NAME.tmpPID` that a killed writer left.
//!
//! **One run's map.** [`MapSession`] is what `loops`, `stream`, `keyframes` and Python use: it
//! takes the lock, loads and checks the map against the run's descriptor, recognises frames the
//! map already holds by their source, appends and saves.

mod appender;
mod encoding;
mod error;
mod file;
mod lock;
mod session;
mod state;

pub use appender::{MapAppender, MapDelta};
pub use encoding::{FORMAT_VERSION, MAGIC, SEGMENT_MAGIC};
pub use error::MapError;
pub use file::PlaceMap;
pub use lock::MapLock;
pub use session::MapSession;
pub use state::{ChainState, MapState};
