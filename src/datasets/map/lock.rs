//! One writer per map: [`MapLock`], an advisory lock on the sidecar `.NAME.lock`, and the
//! clean-up of temporaries a killed writer left.

use super::error::MapError;
use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// An advisory write lock on a map file, held until dropped; the operating system releases it
/// when the holder dies. The lock lives on `.NAME.lock` beside the map (the map itself is
/// replaced by every save), which records the holder's PID.
#[derive(Debug)]
pub struct MapLock {
    file: File,
}

impl Drop for MapLock {
    /// Unlocks explicitly before the file closes: a child process forked by another thread
    /// (between its fork and exec) may briefly share the descriptor, and closing ours alone
    /// would leave the lock held until that child execs.
    fn drop(&mut self) {
        let _ = fs4::FileExt::unlock(&self.file);
    }
}

impl MapLock {
    /// Takes the lock of the map at `path`, or fails at once with [`MapError::Locked`].
    pub fn acquire(path: &Path) -> Result<MapLock, MapError> {
        let folder = path.parent().filter(|p| !p.as_os_str().is_empty());
        if let Some(folder) = folder.filter(|f| !f.is_dir()) {
            return Err(MapError::MissingFolder {
                path: path.to_path_buf(),
                folder: folder.to_path_buf(),
                source: io::ErrorKind::NotFound.into(),
            });
        }
        let lock_path = sidecar(path, "lock");
        let io_err = |source| MapError::Io {
            path: lock_path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&lock_path)
            .map_err(io_err)?;
        match fs4::FileExt::try_lock(&file) {
            Ok(()) => {}
            Err(fs4::TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(MapError::Locked {
                    path: path.to_path_buf(),
                    holder: text.trim().parse().ok(),
                });
            }
            Err(fs4::TryLockError::Error(source)) => return Err(io_err(source)),
        }
        file.set_len(0).map_err(io_err)?;
        file.seek(SeekFrom::Start(0)).map_err(io_err)?;
        write!(file, "{}", std::process::id()).map_err(io_err)?;
        file.flush().map_err(io_err)?;
        Ok(MapLock { file })
    }

    /// The lock file of the map at `path`.
    pub fn lock_path(path: &Path) -> PathBuf {
        sidecar(path, "lock")
    }
}

/// `.NAME.suffix` beside `path`.
pub(super) fn sidecar(path: &Path, suffix: &str) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.{suffix}"))
}

/// Removes `.NAME.tmpPID` files of `path` whose writer is no longer running.
pub(super) fn remove_stale_temporaries(path: &Path) {
    let Some(name) = path.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return;
    };
    let folder = match path.parent() {
        Some(parent) if !parent.as_os_str().is_empty() => parent,
        _ => Path::new("."),
    };
    let prefix = format!(".{name}.tmp");
    let Ok(entries) = std::fs::read_dir(folder) else {
        return;
    };
    for entry in entries.flatten() {
        let file_name = entry.file_name();
        let Some(pid) = file_name
            .to_str()
            .and_then(|f| f.strip_prefix(&prefix))
            .and_then(|pid| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` is running (Linux: `/proc/PID`; elsewhere assumed running).
pub(super) fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new("/proc").join(pid.to_string()).exists()
    } else {
        true
    }
}
