//! Checkpoint files: a run's full state, written atomically, read back only when whole.
//!
//! Layout: 8 magic bytes (format and version), the FNV-1a hash of the body (8 bytes,
//! little endian), then the body in postcard (serde's compact binary form: every f64 as
//! its 8 bytes, so the state comes back bit for bit, infinities included). A file that
//! was cut short or altered fails the hash and is refused, never half-read.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::io::hash::{FNV_START, fnv1a};

/// Format tag; bump the digits when the body's layout changes.
const MAGIC: &[u8; 8] = b"PFCKPT03";

/// The checkpoint of a run folder.
pub fn path(dir: &Path) -> PathBuf {
    dir.join("checkpoint.bin")
}

/// Remove the checkpoint of `dir`, if any (a finished run's, or an older run's that a
/// fresh run in the same folder must not leave to be resumed).
pub fn remove(dir: &Path) -> Result<()> {
    let p = path(dir);
    match std::fs::remove_file(&p) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("removing {}", p.display()))
        }
        _ => Ok(()),
    }
}

pub fn write<T: Serialize>(dir: &Path, value: &T) -> Result<()> {
    let body = postcard::to_stdvec(value).context("encoding the checkpoint")?;
    let mut bytes = Vec::with_capacity(body.len() + 16);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&fnv1a(FNV_START, &body).to_le_bytes());
    bytes.extend_from_slice(&body);
    crate::io::write_atomic(&path(dir), &bytes)
}

pub fn read<T: DeserializeOwned>(dir: &Path) -> Result<T> {
    let p = path(dir);
    let bytes = std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?;
    decode(&bytes).with_context(|| format!("{} is not a usable checkpoint", p.display()))
}

/// The first value of the checkpoint body in `dir` (a body that begins with a `T`): what
/// a reader needs to know before it can choose the type of the rest.
pub fn read_prefix<T: DeserializeOwned>(dir: &Path) -> Result<T> {
    let p = path(dir);
    let bytes = std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?;
    envelope(&bytes)
        .and_then(|body| postcard::take_from_bytes(body).context("decoding the checkpoint body"))
        .map(|(value, _rest)| value)
        .with_context(|| format!("{} is not a usable checkpoint", p.display()))
}

/// Whether the checkpoint in `dir` is whole (its tag and hash are right), without
/// decoding it.
pub fn verify(dir: &Path) -> Result<()> {
    let p = path(dir);
    let bytes = std::fs::read(&p).with_context(|| format!("reading {}", p.display()))?;
    envelope(&bytes)
        .map(|_| ())
        .with_context(|| format!("{} is not a usable checkpoint", p.display()))
}

/// The body of a whole checkpoint file.
fn envelope(bytes: &[u8]) -> Result<&[u8]> {
    if bytes.len() < 16 || &bytes[..8] != MAGIC {
        bail!("not a panflow checkpoint of this version (tag {:?})", MAGIC);
    }
    let (hash, body) = bytes[8..].split_at(8);
    if fnv1a(FNV_START, body).to_le_bytes() != hash {
        bail!("its hash does not match its contents (cut short or altered)");
    }
    Ok(body)
}

fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T> {
    postcard::from_bytes(envelope(bytes)?).context("decoding the checkpoint body")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_is_exact_and_damage_is_refused() {
        let tmp = tempfile::Builder::new()
            .prefix("panflow-ckpt-")
            .tempdir()
            .unwrap();
        let dir = tmp.path();
        let v = (
            vec![0.1f64, f64::NEG_INFINITY, -0.0, f64::MIN_POSITIVE],
            7u64,
        );
        write(dir, &v).unwrap();
        let back: (Vec<f64>, u64) = read(dir).unwrap();
        let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.0), bits(&v.0));
        assert_eq!(back.1, 7);
        let mut bytes = std::fs::read(path(dir)).unwrap();
        // Every cut and every flipped byte is refused.
        for cut in 0..bytes.len() {
            assert!(
                decode::<(Vec<f64>, u64)>(&bytes[..cut]).is_err(),
                "cut at {cut}"
            );
        }
        for k in 0..bytes.len() {
            bytes[k] ^= 0x40;
            assert!(decode::<(Vec<f64>, u64)>(&bytes).is_err(), "flip at {k}");
            bytes[k] ^= 0x40;
        }
    }
}
