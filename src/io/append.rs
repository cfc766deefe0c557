//! A file that grows by appends and can be cut back to an earlier length: the single-file
//! trajectories and the impact log. A checkpoint keeps the length written so far; a run
//! resumed from it cuts off what the killed process wrote after it, so no line is lost or
//! doubled.

use std::io::{Seek, SeekFrom, Write};
use std::path::Path;

use anyhow::{Context, Result};

pub struct Appender {
    file: std::fs::File,
    bytes: u64,
}

impl Appender {
    /// Open `path` (created if absent) cut to its first `bytes` bytes, for appending.
    pub fn open(path: &Path, bytes: u64) -> Result<Appender> {
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(path)
            .with_context(|| format!("opening {}", path.display()))?;
        file.set_len(bytes)?;
        file.seek(SeekFrom::Start(bytes))?;
        Ok(Appender { file, bytes })
    }

    pub fn write(&mut self, text: &str) -> Result<()> {
        self.file.write_all(text.as_bytes())?;
        self.bytes += text.len() as u64;
        Ok(())
    }

    /// Everything written so far on disk; the length a checkpoint keeps.
    pub fn flush(&mut self) -> Result<u64> {
        self.file.sync_data()?;
        Ok(self.bytes)
    }
}
