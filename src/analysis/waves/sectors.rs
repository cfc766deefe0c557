//! The surface's sectors and their lifetimes, and the report of the surface probe: for
//! each ring, field and mode, the time mean of the complex mode in the lab frame and in
//! the orbit's (a persistent pattern, resolved beyond three errors), the lifetime of its
//! modulation, and the mode's space–time spectrum with its peaks (`spectra.rs`).

use num_complex::Complex64 as C;
use serde::{Deserialize, Serialize};

use super::spectra::{Peak, amplitude_floor, fft, peaks, segment_length, spectrum};
use super::{RESOLVED, null_as_nan};
use crate::observe::surface::{BINS, M_MAX, QUANTITIES, RINGS, SurfaceProbe};

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SurfaceReport {
    pub drive_hz: f64,
    pub sample_every_s: f64,
    pub samples: usize,
    pub segments: usize,
    pub segment_samples: usize,
    pub rings: Vec<RingReport>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RingReport {
    /// Inner and outer radius over R.
    pub inner: f64,
    pub outer: f64,
    pub fields: Vec<FieldReport>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FieldReport {
    pub name: String,
    pub unit: String,
    /// The time mean of the ring's mean (m = 0).
    pub mean: f64,
    pub modes: Vec<ModeReport>,
    /// f (Hz) from −f_Nyquist up; `power[m][k]` for m = 0…8, unit² per Hz.
    pub frequencies_hz: Vec<f64>,
    pub power: Vec<Vec<f64>>,
    pub power_stderr: Vec<Vec<f64>>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModeReport {
    pub m: usize,
    pub lab: Persistent,
    pub orbit: Persistent,
    /// rms of |a_m − ā_m| in the lab frame, and the shot-noise rms of |a_m| that a bed
    /// without any pattern would show.
    pub rms: f64,
    pub noise_rms: f64,
    pub lifetime_lab: Option<Lifetime>,
    pub lifetime_orbit: Option<Lifetime>,
    /// The strongest spectral peak (resolved or not), and every resolved one, strongest
    /// first.
    pub peak: Option<Peak>,
    pub peaks: Vec<Peak>,
    /// The amplitude A of the weakest wave `A cos(mθ − 2πft)` resolved at the median
    /// floor: its main bin holds ⅔ of its power (Hann), which must reach four floors.
    #[serde(deserialize_with = "null_as_nan")]
    pub amplitude_floor: f64,
}

/// The time mean of a mode: |ā|, its error, its phase (the pattern's crest sits at
/// θ = −phase/m).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Persistent {
    pub amplitude: f64,
    #[serde(deserialize_with = "null_as_nan")]
    pub stderr: f64,
    pub phase_deg: f64,
    pub resolved: bool,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Lifetime {
    pub seconds: f64,
    /// Still correlated at the longest lag looked at: `seconds` is a lower bound.
    pub lower_bound: bool,
    /// Half the difference of the lifetimes of the run's two halves (each centred on its
    /// own mean): its error; none when a half has none or only a bound.
    pub spread: Option<f64>,
}

/// The series of `probe` reduced, with the drive's frequency and the sample clock; the
/// persistent patterns' errors from `blocks` block means.
pub fn surface(probe: &SurfaceProbe, drive_hz: f64, dt: f64, blocks: usize) -> SurfaceReport {
    let t = probe.samples();
    let segment = segment_length(t, drive_hz, dt);
    let rings = RINGS
        .iter()
        .enumerate()
        .map(|(ring, &(inner, outer))| RingReport {
            inner,
            outer,
            fields: QUANTITIES
                .iter()
                .enumerate()
                .map(|(q, name)| field(probe, ring, q, name, drive_hz, dt, blocks, segment))
                .collect(),
        })
        .collect();
    SurfaceReport {
        drive_hz,
        sample_every_s: dt,
        samples: t,
        segments: t.checked_div(segment).unwrap_or(0),
        segment_samples: segment,
        rings,
    }
}

#[allow(clippy::too_many_arguments)]
fn field(
    probe: &SurfaceProbe,
    ring: usize,
    q: usize,
    name: &str,
    drive_hz: f64,
    dt: f64,
    blocks: usize,
    segment: usize,
) -> FieldReport {
    let t = probe.samples();
    let omega = std::f64::consts::TAU * drive_hz;
    let series = |m: usize| -> Vec<C> {
        (0..t)
            .map(|k| {
                let (re, im) = probe.mode(k, ring, q, m);
                C::new(re, im)
            })
            .collect()
    };
    let noise =
        (0..t).map(|k| probe.noise(k, ring, q)).sum::<f64>() / t.max(1) as f64 / BINS as f64;
    let mut power = Vec::new();
    let mut power_stderr = Vec::new();
    let mut frequencies_hz = Vec::new();
    let mut modes = Vec::new();
    let mut mean = 0.0;
    for m in 0..=M_MAX {
        let z = series(m);
        let lab_mean = persistent(&z, blocks);
        let centred: Vec<C> = z.iter().map(|x| x - lab_mean.1).collect();
        let (freqs, p, se) = spectrum(&centred, dt, segment);
        if m == 0 {
            mean = lab_mean.1.re;
            frequencies_hz = freqs.clone();
        } else {
            let turned: Vec<C> = z
                .iter()
                .zip(&probe.times)
                .map(|(x, &time)| x * C::from_polar(1.0, m as f64 * omega * time))
                .collect();
            let orbit_mean = persistent(&turned, blocks);
            let orbit_centred: Vec<C> = turned.iter().map(|x| x - orbit_mean.1).collect();
            let candidates = peaks(&freqs, &p, &se, m, drive_hz);
            let rms = (centred.iter().map(|x| x.norm_sqr()).sum::<f64>() / t.max(1) as f64).sqrt();
            modes.push(ModeReport {
                m,
                lab: lab_mean.0,
                orbit: orbit_mean.0,
                rms,
                noise_rms: noise.sqrt(),
                lifetime_lab: with_spread(lifetime(&centred, noise, dt), &centred, noise, dt),
                lifetime_orbit: with_spread(
                    lifetime(&orbit_centred, noise, dt),
                    &orbit_centred,
                    noise,
                    dt,
                ),
                peak: candidates.first().copied(),
                peaks: candidates.iter().filter(|c| c.resolved).copied().collect(),
                amplitude_floor: amplitude_floor(&freqs, &p),
            });
        }
        power.push(p);
        power_stderr.push(se);
    }
    FieldReport {
        name: name.to_string(),
        unit: if q == 0 { "m" } else { "m/s" }.to_string(),
        mean,
        modes,
        frequencies_hz,
        power,
        power_stderr,
    }
}

/// The mean of `z` and its error from `blocks` equal block means (the last, short block
/// left out of the error): `stderr² = (var Re + var Im)/B` of the block means.
fn persistent(z: &[C], blocks: usize) -> (Persistent, C) {
    let n = z.len().max(1);
    let mean: C = z.iter().sum::<C>() / n as f64;
    let per = z.len() / blocks.max(1);
    let stderr = if blocks >= 2 && per > 0 {
        let means: Vec<C> = z
            .chunks_exact(per)
            .take(blocks)
            .map(|b| b.iter().sum::<C>() / per as f64)
            .collect();
        let bm = means.iter().sum::<C>() / means.len() as f64;
        let var = means.iter().map(|x| (x - bm).norm_sqr()).sum::<f64>() / (means.len() - 1) as f64;
        (var / means.len() as f64).sqrt()
    } else {
        f64::NAN
    };
    (
        Persistent {
            amplitude: mean.norm(),
            stderr,
            phase_deg: mean.arg().to_degrees(),
            resolved: mean.norm() > RESOLVED * stderr,
        },
        mean,
    )
}

/// `life` with its spread from the two halves of `z`.
fn with_spread(life: Option<Lifetime>, z: &[C], noise: f64, dt: f64) -> Option<Lifetime> {
    let half = |part: &[C]| {
        let m = part.iter().sum::<C>() / part.len().max(1) as f64;
        let centred: Vec<C> = part.iter().map(|x| x - m).collect();
        lifetime(&centred, noise, dt).filter(|l| !l.lower_bound)
    };
    let (a, b) = z.split_at(z.len() / 2);
    life.map(|l| Lifetime {
        spread: match (half(a), half(b)) {
            (Some(x), Some(y)) => Some(0.5 * (x.seconds - y.seconds).abs()),
            _ => None,
        },
        ..l
    })
}

/// The 1/e time of |C(τ)| of the centred series `z`, the shot noise `noise` (per sample,
/// white) taken out of its variance; None when nothing is left above the noise.
fn lifetime(z: &[C], noise: f64, dt: f64) -> Option<Lifetime> {
    let t = z.len();
    if t < 8 {
        return None;
    }
    let size = (2 * t).next_power_of_two();
    let mut x: Vec<C> = z.to_vec();
    x.resize(size, C::new(0.0, 0.0));
    fft(&mut x);
    for v in x.iter_mut() {
        *v = C::new(v.norm_sqr(), 0.0);
    }
    // The inverse transform of |X|² by the forward one on the conjugate.
    x.iter_mut().for_each(|v| *v = v.conj());
    fft(&mut x);
    let r = |lag: usize| x[lag].conj().norm() / (size as f64 * (t - lag) as f64);
    let signal = r(0) - noise;
    if signal <= 0.0 {
        return None;
    }
    let longest = t / 4;
    let mut before = 1.0;
    for lag in 1..=longest {
        let c = r(lag) / signal;
        if c < (-1.0f64).exp() {
            let frac = (before - (-1.0f64).exp()) / (before - c);
            return Some(Lifetime {
                seconds: (lag as f64 - 1.0 + frac) * dt,
                lower_bound: false,
                spread: None,
            });
        }
        before = c;
    }
    Some(Lifetime {
        seconds: longest as f64 * dt,
        lower_bound: true,
        spread: None,
    })
}

/// What summary.json keeps of a surface report: per ring and field, the mode whose
/// time mean stands out most from its error in each frame, the strongest resolved
/// spectral peak off the orbit's m·f_drive and on it (null if none) and the noise floor.
pub fn digest(report: &SurfaceReport) -> serde_json::Value {
    let best = |modes: &[ModeReport], frame: fn(&ModeReport) -> Persistent| {
        modes
            .iter()
            .max_by(|a, b| {
                let z = |m: &ModeReport| frame(m).amplitude / frame(m).stderr;
                z(a).total_cmp(&z(b))
            })
            .map(|m| {
                let p = frame(m);
                serde_json::json!({"m": m.m, "amplitude": p.amplitude, "stderr": p.stderr,
                    "resolved": p.resolved})
            })
    };
    let rings: Vec<serde_json::Value> = report
        .rings
        .iter()
        .map(|ring| {
            let mut fields = serde_json::Map::new();
            for f in &ring.fields {
                let strongest = |locked: bool| {
                    f.modes
                        .iter()
                        .flat_map(|m| m.peaks.iter().map(move |p| (m.m, p)))
                        .filter(|(_, p)| p.locked_to_orbit == locked)
                        .max_by(|a, b| a.1.amplitude.total_cmp(&b.1.amplitude))
                        .map(|(m, p)| {
                            serde_json::json!({"m": m, "frequency_hz": p.frequency_hz,
                                "amplitude": p.amplitude, "asymmetry": p.asymmetry})
                        })
                };
                fields.insert(
                    f.name.clone(),
                    serde_json::json!({
                        "sector_lab": best(&f.modes, |m| m.lab),
                        "sector_orbit": best(&f.modes, |m| m.orbit),
                        "wave_free": strongest(false),
                        "wave_locked_to_orbit": strongest(true),
                        "noise_rms": f.modes.first().map(|m| m.noise_rms),
                    }),
                );
            }
            serde_json::json!({"inner": ring.inner, "outer": ring.outer, "fields": fields})
        })
        .collect();
    serde_json::json!({"file": "surface_waves.json", "rings": rings})
}

#[cfg(test)]
mod tests {
    use super::super::noise;
    use super::*;

    #[test]
    fn a_persistent_pattern_of_one_block_reads_back_without_an_error() {
        // One block: no error, NaN, written as null.
        let z: Vec<C> = (0..4096)
            .map(|k| C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let (p, _) = persistent(&z, 1);
        let text = serde_json::to_string(&p).unwrap();
        let back: Persistent = serde_json::from_str(&text).unwrap();
        assert!(back.stderr.is_nan(), "{text}");
    }

    #[test]
    fn a_fixed_pattern_is_persistent_and_lives_the_whole_run_and_noise_is_neither() {
        let fixed: Vec<C> = (0..4000)
            .map(|k| C::from_polar(0.01, 0.3) + 0.002 * C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let (p, _) = persistent(&fixed, 20);
        assert!(p.resolved && (p.amplitude - 0.01).abs() < 1e-4);
        assert!((p.phase_deg - 0.3f64.to_degrees()).abs() < 1.0);
        // A pattern turning at a steady rate keeps |C| = 1: a lower bound at T/4.
        let turning: Vec<C> = (0..4000)
            .map(|k| C::from_polar(0.01, 0.05 * k as f64))
            .collect();
        let life = lifetime(&turning, 0.0, 0.001).unwrap();
        assert!(life.lower_bound && (life.seconds - 1.0).abs() < 1e-9);
        // White noise of known variance: nothing above the noise, whatever the mean.
        let white: Vec<C> = (0..4000)
            .map(|k| C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let var = 2.0 / 12.0;
        assert!(lifetime(&white, var * 1.05, 0.001).is_none());
        let (q, _) = persistent(&white, 20);
        assert!(!q.resolved, "{q:?}");
        // A red process, x_{k+1} = ρ x_k + noise: |C(τ)| = ρ^τ, lifetime −dt/ln ρ.
        let rho: f64 = 0.98;
        let mut x = C::new(0.0, 0.0);
        let red: Vec<C> = (0..200_000)
            .map(|k| {
                x = x * rho + C::new(noise(2 * k), noise(2 * k + 1));
                x
            })
            .collect();
        let life = lifetime(&red, 0.0, 0.001).unwrap();
        let want = -0.001 / rho.ln();
        assert!(
            !life.lower_bound && (life.seconds - want).abs() < 0.15 * want,
            "{life:?}"
        );
    }
}
