//! The paper's open question, measured (issue 24): surface waves, sectors and a
//! secondary circulation, from the series of `observe::surface` and the blocks of
//! `observe::meridional`. Three subjects, a file each: the spectral tools (`spectra.rs`:
//! Welch's spectrum, the FFT, peaks and their floors), the surface's sectors and their
//! lifetimes (`sectors.rs`, with the surface report that uses both), and the stream
//! function with its roll cells (`stream.rs`).
//!
//! For each ring, field (surface height, tangential velocity) and mode m = 1…8:
//!
//! - **Sectors**: the time mean ā_m of the complex mode, in the lab frame and in the frame
//!   turning with the orbit (`a'_m = a_m e^{imωt}`), with its error from block means; a
//!   pattern is *resolved* when |ā_m| exceeds three errors. Its *lifetime*: the lag at
//!   which the modulation's autocorrelation |C(τ)|, with the shot noise taken out, falls
//!   below 1/e (a lower bound when it stays above to the longest lag, a quarter of the
//!   run).
//! - **Waves**: the space–time spectrum P_m(f) (Welch: Hann-windowed segments of a power of
//!   two samples, ≥ 8 of them, their spread giving each bin's error), with f > 0 for a
//!   pattern turning counter-clockwise (with the orbit): `h = A cos(mθ − 2πft)` puts
//!   (A/2)² of power at +f. A peak is a local maximum away from f = 0; its noise floor
//!   the median of the bins near it; it is *resolved* when it exceeds the floor by three
//!   errors and four times.
//!   A peak at f = m·f_drive is a pattern fixed in the orbit's frame; standing waves have
//!   equal peaks at ±f.
//!
//! The stream function of the azimuthally averaged flow, `Ψ(ρ, ζ)`: the particle flux
//! outward through the cylinder of radius ρ below height ζ (particles per second; > 0
//! where the flow below runs outward). Roll cells are its 4-connected regions of one sign
//! beyond two errors whose peak lies beyond four; a cell with Ψ < 0 flows outward on top
//! (ω_r > 0 of Eq. 10), Ψ > 0 inward on top.

pub mod sectors;
pub mod spectra;
pub mod stream;

pub use sectors::{
    FieldReport, Lifetime, ModeReport, Persistent, RingReport, SurfaceReport, digest, surface,
};
pub use spectra::{Peak, spectrum};
pub use stream::{RollCell, StreamReport, stream};

use serde::Deserialize;

/// Significance of a persistent pattern and of a spectral peak, in errors.
pub(super) const RESOLVED: f64 = 3.0;

/// serde_json writes NaN (an error from fewer than two blocks, an asymmetry without its
/// mirror bin) as null; read null back as NaN.
pub(super) fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`null_as_nan`] for each of a list.
pub(super) fn nulls_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect())
}

#[cfg(test)]
/// A deterministic stand-in for white noise, uniform on [−½, ½): splitmix64.
pub(super) fn noise(k: usize) -> f64 {
    let mut x = (k as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 31;
    (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}
