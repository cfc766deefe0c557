//! Files in and out: extended XYZ states and trajectories, VTK and LAMMPS frames, state
//! hashes, huge pages for the large tables, the progress line.

pub mod append;
pub mod hash;
pub mod hugepages;
pub mod lammps;
pub mod progress;
pub mod trajectory;
pub mod vtk;
pub mod xyz;

use std::path::Path;

use anyhow::{Context, Result};

/// Write a whole file atomically: to a temporary file beside it, flushed to disk, then
/// renamed over the target, so a reader (a resuming run or sweep) sees the old file or
/// the new one, never a part, even after a kill or a crash of the node.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = std::path::PathBuf::from(tmp);
    let mut f =
        std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    f.write_all(bytes)
        .and_then(|_| f.sync_all())
        .with_context(|| format!("writing {}", tmp.display()))?;
    drop(f);
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    // The rename itself is durable once the folder is flushed (where the OS allows it).
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty())
        && let Ok(d) = std::fs::File::open(dir)
    {
        let _ = d.sync_all();
    }
    Ok(())
}
