//! Bags a recorder left open: while a bag is written its folder holds [`OPEN_MARKER`] with the
//! recorder's process id, removed once the bag is finished. A folder whose marker names a process
//! that is gone was left by a recorder killed hard (or a machine that went down); the next recorder
//! started on the same output folder recovers it ([`rcp_bagfile::recover_bag`]: the damaged file kept
//! as `<file>.damaged`) so that every reader opens it, then removes the marker.
use std::path::{Path, PathBuf};

use rcp_bagfile::{durable, BagError, FileRecovery, RecoverReport};
use tracing::{info, warn};

/// The file in a bag folder that says a recorder is writing it.
pub const OPEN_MARKER: &str = ".recording";

/// Marks `dir` as being written by this process (synced, so the mark survives a power cut).
pub fn mark_open(dir: &Path) -> Result<(), BagError> {
    durable::write_atomic(&dir.join(OPEN_MARKER), format!("{}\n", std::process::id()).as_bytes())
}

/// Removes the mark once the bag is finished.
pub fn mark_finished(dir: &Path) -> Result<(), BagError> {
    let marker = dir.join(OPEN_MARKER);
    match std::fs::remove_file(&marker) {
        Ok(()) => durable::sync_dir(dir),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(source) => Err(BagError::Io { path: marker, source }),
    }
}

/// Whether the process of `pid` is running (Linux: it has a `/proc` entry).
fn running(pid: u32) -> bool {
    Path::new("/proc").join(pid.to_string()).exists()
}

/// Whether a marker's text names a writer that is gone: a process id that is not running, or that is
/// this process (a recorder of an earlier boot or container that had the same id), or no id at all
/// (the marker was being written when the recorder died).
pub fn writer_gone(marker_text: &str, own_pid: u32, is_running: impl Fn(u32) -> bool) -> bool {
    match marker_text.trim().parse::<u32>() {
        Ok(pid) => pid == own_pid || !is_running(pid),
        Err(_) => true,
    }
}

/// The bag folders under `parent` that a recorder left open, oldest first; `except` (this run's bag)
/// is never one of them.
pub fn left_open(parent: &Path, except: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return Vec::new();
    };
    let own = std::process::id();
    let mut dirs: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && p != except)
        .filter(|p| std::fs::read_to_string(p.join(OPEN_MARKER)).is_ok_and(|t| writer_gone(&t, own, running)))
        .collect();
    dirs.sort();
    dirs
}

/// Recovers each bag, logging what was lost, and removes its mark once it reads. A bag that cannot
/// be recovered keeps its mark, so the next start tries again, and `rcp_bag recover` names the problem.
pub fn recover_all(dirs: &[PathBuf]) -> Vec<(PathBuf, Result<RecoverReport, BagError>)> {
    let mut out = Vec::new();
    for dir in dirs {
        info!(dir = %dir.display(), "recovering the bag a previous recorder left open");
        let result = rcp_bagfile::recover_bag(dir, &mut |_| {}).and_then(|report| {
            mark_finished(dir)?;
            Ok(report)
        });
        match &result {
            Ok(report) => {
                for f in &report.files {
                    if let FileRecovery::Rebuilt { path, kept_as, messages, lost, .. } = f {
                        let lost_messages: u64 = lost.iter().flat_map(|l| l.messages_by_topic.values()).sum();
                        let lost_bytes: u64 = lost.iter().map(|l| l.end - l.start).sum();
                        info!(file = %path.display(), kept_as = %kept_as.display(), messages, lost_bytes, lost_messages, "file recovered");
                    }
                }
                info!(dir = %dir.display(), messages = report.metadata.message_count, "bag recovered");
            }
            Err(e) => warn!(dir = %dir.display(), error = %e, "could not recover the bag a previous recorder left open; try `rcp_bag recover`"),
        }
        out.push((dir.clone(), result));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_marker_of_a_gone_process_or_of_our_own_id_is_left_over() {
        let alive = |pid: u32| pid == 10;
        assert!(!writer_gone("10\n", 99, alive), "a running recorder's bag is its own");
        assert!(writer_gone("11\n", 99, alive));
        assert!(writer_gone("99\n", 99, alive), "our id from an earlier life");
        assert!(writer_gone("", 99, alive), "marker half written");
    }

    #[test]
    fn open_bags_of_dead_recorders_are_found_and_the_current_one_is_not() {
        let tmp = tempfile::tempdir().expect("tmp");
        let (dead, live, finished, current) =
            (tmp.path().join("a"), tmp.path().join("b"), tmp.path().join("c"), tmp.path().join("d"));
        for d in [&dead, &live, &finished, &current] {
            std::fs::create_dir(d).expect("dir");
        }
        // No process has id u32::MAX - 1 (Linux pids stay below 2^22).
        std::fs::write(dead.join(OPEN_MARKER), format!("{}\n", u32::MAX - 1)).expect("marker");
        std::fs::write(live.join(OPEN_MARKER), "1\n").expect("marker");
        mark_open(&current).expect("mark");
        mark_open(&finished).expect("mark");
        mark_finished(&finished).expect("unmark");
        assert_eq!(left_open(tmp.path(), &current), vec![dead]);
    }
}
