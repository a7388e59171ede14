//! File operations that survive a crash or a power cut: data synced before a rename makes it
//! visible, the directory synced after, and nothing existing replaced by a file kept aside.
use std::fs::File;
use std::io::Write;
use std::path::{Path, PathBuf};

use crate::error::{io_err, Result};

/// Makes the directory's entries (new, renamed or removed files) durable.
pub fn sync_dir(dir: &Path) -> Result<()> {
    File::open(dir).and_then(|d| d.sync_all()).map_err(io_err(dir))
}

/// Writes `path` whole or not at all: a temporary file beside it, synced, renamed over it, then the
/// directory synced. A crash leaves the old content or the new, never half of either.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let dir = parent(path);
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let tmp = dir.join(unique_temp_name(&name));
    let mut f = File::create(&tmp).map_err(io_err(&tmp))?;
    f.write_all(bytes).and_then(|()| f.sync_all()).map_err(io_err(&tmp))?;
    drop(f);
    std::fs::rename(&tmp, path).map_err(io_err(path))?;
    sync_dir(&dir)
}

/// A hidden name for a temporary file beside `name`, unique to this process and call, so that two
/// processes (a recorder recovering a bag at start, and `rcp_bag recover` on the same bag) never
/// write the same temporary file.
pub fn unique_temp_name(name: &str) -> String {
    static NEXT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let n = NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    format!(".{name}.{}-{n}.tmp", std::process::id())
}

/// Gives the file at `path` a second name, `<name>.<suffix>` (or `<name>.<suffix>.1`, `.2`, ... when
/// taken), without copying or touching its bytes, and returns it. A hard link never replaces an
/// existing file, so nothing kept aside before is lost. On a filesystem without hard links the file
/// is renamed to a name that does not exist instead (then `path` is free until the caller fills it).
pub fn keep_aside(path: &Path, suffix: &str) -> Result<PathBuf> {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for n in 0u32.. {
        let aside = if n == 0 { format!("{name}.{suffix}") } else { format!("{name}.{suffix}.{n}") };
        let target = path.with_file_name(aside);
        match std::fs::hard_link(path, &target) {
            Ok(()) => return Ok(target),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) if matches!(e.kind(), std::io::ErrorKind::Unsupported | std::io::ErrorKind::PermissionDenied) => {
                if target.exists() {
                    continue;
                }
                std::fs::rename(path, &target).map_err(io_err(&target))?;
                return Ok(target);
            }
            Err(e) => return Err(io_err(&target)(e)),
        }
    }
    unreachable!("u32 names run out only after 4 billion kept files")
}

fn parent(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keep_aside_never_replaces_an_earlier_copy() {
        let tmp = tempfile::tempdir().expect("tmp");
        let f = tmp.path().join("bag_0.mcap");
        std::fs::write(&f, b"first").expect("write");
        let a = keep_aside(&f, "damaged").expect("aside");
        assert_eq!(a, tmp.path().join("bag_0.mcap.damaged"));
        std::fs::write(tmp.path().join("new"), b"second").expect("write");
        std::fs::rename(tmp.path().join("new"), &f).expect("rename");
        let b = keep_aside(&f, "damaged").expect("aside");
        assert_eq!(b, tmp.path().join("bag_0.mcap.damaged.1"));
        assert_eq!(std::fs::read(&a).expect("read"), b"first");
        assert_eq!(std::fs::read(&b).expect("read"), b"second");
    }

    #[test]
    fn write_atomic_replaces_whole_and_leaves_no_temporary() {
        let tmp = tempfile::tempdir().expect("tmp");
        let f = tmp.path().join("metadata.yaml");
        write_atomic(&f, b"one").expect("write");
        write_atomic(&f, b"two").expect("write");
        assert_eq!(std::fs::read(&f).expect("read"), b"two");
        let names: Vec<_> = std::fs::read_dir(tmp.path()).expect("ls").map(|e| e.expect("e").file_name()).collect();
        assert_eq!(names, vec![std::ffi::OsString::from("metadata.yaml")]);
    }
}
