//! The paper's open question, measured (issue 24): surface waves, sectors and a
//! secondary circulation, from the series of `observe::surface` and the blocks of
//! `observe::meridional`.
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

use num_complex::Complex64 as C;
use serde::{Deserialize, Serialize};

use crate::observe::meridional::Meridional;
use crate::observe::surface::{BINS, M_MAX, QUANTITIES, RINGS, SurfaceProbe};

/// Significance of a persistent pattern and of a spectral peak, in errors.
const RESOLVED: f64 = 3.0;
/// A spectral peak must also exceed this many floors (≈ 500 bins each ask a chance).
const PEAK_OVER_FLOOR: f64 = 4.0;
/// Bins about f = 0 left out of the floor and the peak search (Hann's main lobe).
const NEAR_ZERO: usize = 3;
/// Bins on each side of a peak whose median is its floor.
const FLOOR_REACH: usize = 16;

/// serde_json writes NaN (an error from fewer than two blocks, an asymmetry without its
/// mirror bin) as null; read null back as NaN.
fn null_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// [`null_as_nan`] for each of a list.
fn nulls_as_nan<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    Ok(Vec::<Option<f64>>::deserialize(d)?
        .into_iter()
        .map(|x| x.unwrap_or(f64::NAN))
        .collect())
}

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

#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Peak {
    pub frequency_hz: f64,
    pub power: f64,
    pub stderr: f64,
    pub floor: f64,
    /// 2 √(∫(P − floor) df) over the peak's five bins: the amplitude A of the wave
    /// `A cos(mθ − 2πft)` it holds, and its error from the bins' errors.
    pub amplitude: f64,
    pub amplitude_stderr: f64,
    /// (P(+|f|) − P(−|f|)) / (P(+|f|) + P(−|f|)) and its error: +1 travelling
    /// counter-clockwise, −1 clockwise, 0 standing.
    #[serde(deserialize_with = "null_as_nan")]
    pub asymmetry: f64,
    #[serde(deserialize_with = "null_as_nan")]
    pub asymmetry_stderr: f64,
    /// The pattern's angular speed 2πf/m (rad/s, > 0 counter-clockwise).
    pub pattern_speed_rad_s: f64,
    /// At f = m·f_drive within 1.5 bins: a pattern fixed in the orbit's frame.
    pub locked_to_orbit: bool,
    pub resolved: bool,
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

/// The segment of the spectra: at least 8 fit into `t` samples. When a drive period is
/// a whole number of samples, the longest whole number of periods, so that f_drive and
/// its harmonics and half (f/2, when the periods are even) fall on bins; else the longest
/// power of two. 0 below 64 samples.
fn segment_length(t: usize, drive_hz: f64, dt: f64) -> usize {
    if t < 64 {
        return 0;
    }
    let period = 1.0 / (drive_hz * dt);
    let whole = period.round();
    if drive_hz > 0.0 && (period - whole).abs() < 1e-6 && whole >= 2.0 {
        let p = whole as usize;
        let mut periods = t / 8 / p;
        if periods % 2 == 1 && periods > 1 {
            periods -= 1;
        }
        if periods >= 2 {
            return periods * p;
        }
    }
    1 << (t / 8).ilog2()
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

/// Welch's estimate of the power spectral density of `z` (sampled every `dt`) over
/// non-overlapping Hann-windowed segments of `segment` samples, f from −1/(2dt) up in
/// steps of 1/(segment·dt): `P(f) = dt/Σw² |Σ w_n z_n e^{+2πi f t_n}|²`, so that
/// `∫P df` is the mean of |z|²; with each bin's standard error over segments.
pub fn spectrum(z: &[C], dt: f64, segment: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let s = z.len().checked_div(segment).unwrap_or(0);
    if s < 2 {
        return (Vec::new(), Vec::new(), Vec::new());
    }
    let window: Vec<f64> = (0..segment)
        .map(|n| {
            let x = std::f64::consts::PI * n as f64 / segment as f64;
            x.sin().powi(2)
        })
        .collect();
    let norm = dt / window.iter().map(|w| w * w).sum::<f64>();
    let (mut sum, mut sum2) = (vec![0.0; segment], vec![0.0; segment]);
    for seg in z.chunks_exact(segment).take(s) {
        // e^{+2πi f t}: the conjugate's forward transform, conjugated back.
        let mut x: Vec<C> = seg.iter().zip(&window).map(|(v, w)| v.conj() * w).collect();
        transform(&mut x);
        for (k, v) in x.iter().enumerate() {
            let p = v.norm_sqr() * norm;
            sum[k] += p;
            sum2[k] += p * p;
        }
    }
    let half = segment / 2;
    let df = 1.0 / (segment as f64 * dt);
    let order = (0..segment).map(|j| (j + half) % segment);
    let (mut f, mut p, mut e) = (Vec::new(), Vec::new(), Vec::new());
    for k in order {
        let signed = if k >= half {
            k as f64 - segment as f64
        } else {
            k as f64
        };
        let mean = sum[k] / s as f64;
        let var = (sum2[k] / s as f64 - mean * mean).max(0.0) * s as f64 / (s - 1) as f64;
        f.push(signed * df);
        p.push(mean);
        e.push((var / s as f64).sqrt());
    }
    (f, p, e)
}

/// `X_k = Σ x_n e^{−2πi kn/N}` in place: the FFT for a power of two, else the direct sum
/// (N², for the segments of a whole number of drive periods).
fn transform(x: &mut [C]) {
    let n = x.len();
    if n.is_power_of_two() {
        return fft(x);
    }
    let twiddle: Vec<C> = (0..n)
        .map(|j| C::from_polar(1.0, -std::f64::consts::TAU * j as f64 / n as f64))
        .collect();
    let out: Vec<C> = (0..n)
        .map(|k| (0..n).map(|j| x[j] * twiddle[(j * k) % n]).sum())
        .collect();
    x.copy_from_slice(&out);
}

/// In-place radix-2 FFT, `X_k = Σ x_n e^{−2πi kn/N}` (N a power of two).
fn fft(x: &mut [C]) {
    let n = x.len();
    assert!(n.is_power_of_two(), "the FFT needs a power of two, not {n}");
    let bits = n.trailing_zeros();
    for i in 0..n {
        let j = i.reverse_bits() >> (usize::BITS - bits);
        if j > i {
            x.swap(i, j);
        }
    }
    let mut len = 2;
    while len <= n {
        let step = C::from_polar(1.0, -std::f64::consts::TAU / len as f64);
        for chunk in x.chunks_exact_mut(len) {
            let mut w = C::new(1.0, 0.0);
            let (a, b) = chunk.split_at_mut(len / 2);
            for (u, v) in a.iter_mut().zip(b.iter_mut()) {
                let t = *v * w;
                *v = *u - t;
                *u += t;
                w *= step;
            }
        }
        len <<= 1;
    }
}

/// The spectral peaks away from f = 0: the local maxima (over ±2 bins, Hann's main
/// lobe), each against its local floor, the median of the bins within ±[`FLOOR_REACH`]
/// outside its lobe (a red spectrum rises towards f = 0, so one floor for all would make
/// its edge a peak). The resolved ones first, strongest first; then the rest, the one
/// that stands out most first.
fn peaks(f: &[f64], p: &[f64], se: &[f64], m: usize, drive_hz: f64) -> Vec<Peak> {
    let n = f.len();
    if n < 2 {
        return Vec::new();
    }
    let zero = n / 2;
    let df = f[1] - f[0];
    let allowed = |k: usize| k.abs_diff(zero) >= NEAR_ZERO;
    let candidates: Vec<Peak> = (0..n)
        .filter(|&k| allowed(k))
        .filter(|&k| (k.saturating_sub(2)..(k + 3).min(n)).all(|j| p[j] <= p[k]))
        .filter_map(|k| {
            let mut near: Vec<f64> = (k.saturating_sub(FLOOR_REACH)..(k + FLOOR_REACH + 1).min(n))
                .filter(|&j| j.abs_diff(k) > 2 && allowed(j))
                .map(|j| p[j])
                .collect();
            if near.is_empty() {
                return None;
            }
            near.sort_by(f64::total_cmp);
            let floor = near[near.len() / 2];
            let lobe = k.saturating_sub(2)..(k + 3).min(n);
            let excess: f64 = lobe.clone().map(|j| (p[j] - floor).max(0.0)).sum::<f64>() * df;
            // σ_A = σ_E / √E for A = 2√E.
            let excess_err = lobe.map(|j| se[j] * se[j]).sum::<f64>().sqrt() * df;
            // The mirror bin −f (the spectrum runs from −n/2 to n/2 − 1); +|f| against −|f|.
            let (asymmetry, asymmetry_stderr) = match (2 * zero).checked_sub(k).filter(|&j| j < n) {
                Some(j) => {
                    let (up, down) = if k > zero { (k, j) } else { (j, k) };
                    let (a, b) = (p[up], p[down]);
                    let s = a + b;
                    // d/da (a−b)/(a+b) = 2b/s², d/db = −2a/s².
                    let err =
                        2.0 * ((b * se[up]).powi(2) + (a * se[down]).powi(2)).sqrt() / (s * s);
                    ((a - b) / s, err)
                }
                None => (f64::NAN, f64::NAN),
            };
            Some(Peak {
                frequency_hz: f[k],
                power: p[k],
                stderr: se[k],
                floor,
                amplitude: 2.0 * excess.sqrt(),
                // With no excess, the amplitude one error of it would give.
                amplitude_stderr: if excess > 0.0 {
                    excess_err / excess.sqrt()
                } else {
                    2.0 * excess_err.sqrt()
                },
                asymmetry,
                asymmetry_stderr,
                pattern_speed_rad_s: std::f64::consts::TAU * f[k] / m as f64,
                locked_to_orbit: (f[k] - m as f64 * drive_hz).abs() < 1.5 * df,
                resolved: p[k] - floor > RESOLVED * se[k] && p[k] > PEAK_OVER_FLOOR * floor,
            })
        })
        .collect();
    let (mut resolved, mut rest): (Vec<Peak>, Vec<Peak>) =
        candidates.into_iter().partition(|c| c.resolved);
    resolved.sort_by(|a, b| b.amplitude.total_cmp(&a.amplitude));
    rest.sort_by(|a, b| (b.power / b.floor).total_cmp(&(a.power / a.floor)));
    resolved.extend(rest);
    resolved
}

/// [`ModeReport::amplitude_floor`] of a spectrum.
fn amplitude_floor(f: &[f64], p: &[f64]) -> f64 {
    if f.len() < 2 {
        return f64::NAN;
    }
    let zero = f.len() / 2;
    let mut away: Vec<f64> = (0..f.len())
        .filter(|&k| k.abs_diff(zero) >= NEAR_ZERO)
        .map(|k| p[k])
        .collect();
    away.sort_by(f64::total_cmp);
    let floor = away[away.len() / 2];
    2.0 * (6.0 * floor * (f[1] - f[0])).sqrt()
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

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StreamReport {
    /// The cells' size (m) and counts; Ψ on `[k][i]` at radius `(i + ½)·cell` and
    /// height `(k + 1)·cell` (the top of vertical cell k), flattened as `k·nr + i`.
    pub cell: f64,
    pub nr: usize,
    pub nz: usize,
    pub psi: Vec<f64>,
    #[serde(deserialize_with = "nulls_as_nan")]
    pub psi_stderr: Vec<f64>,
    /// The largest |Ψ| at the top over its error: the net flux through each cylinder,
    /// zero in a steady bed, so this checks the measure (≲ 3).
    pub top_flux_sigmas: f64,
    /// The same Ψ from the vertical flux (upward through the disc of radius ρ at height
    /// ζ, Ψ_z = −Ψ in a steady bed), against it: the rms over the cells of their
    /// averages' sum over its block error, about 1 where they agree. An independent
    /// check, from the other velocity component.
    #[serde(deserialize_with = "null_as_nan")]
    pub continuity: f64,
    /// The roll cells, strongest first.
    pub cells: Vec<RollCell>,
}

#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RollCell {
    /// "outward" or "inward": where the top of the cell flows.
    pub top_flows: String,
    /// Ψ at the cell's extremum (particles per second) and its error.
    pub peak: f64,
    #[serde(deserialize_with = "null_as_nan")]
    pub stderr: f64,
    /// Where the extremum sits: ρ/R and ζ/H.
    pub rho_over_r: f64,
    pub zeta_over_h: f64,
    /// How many σ/2 cells the roll spans.
    pub area_cells: usize,
    /// |peak| over the strongest roll's.
    pub strength: f64,
}

/// Ψ of the meridional blocks, for a pan of radius `radius` and depth `depth`.
pub fn stream(mer: &Meridional, radius: f64, depth: f64) -> StreamReport {
    let (nr, nz, cell) = (mer.nr, mer.nz, mer.cell);
    let per_block: Vec<Vec<f64>> = mer
        .blocks
        .iter()
        .map(|b| {
            let mut psi = vec![0.0; nr * nz];
            for i in 0..nr {
                let mut acc = 0.0;
                for k in 0..nz {
                    acc += b[k * nr + i][0] / cell;
                    psi[k * nr + i] = acc;
                }
            }
            psi
        })
        .collect();
    let nb = per_block.len();
    let mut psi = vec![0.0; nr * nz];
    let mut se = vec![f64::NAN; nr * nz];
    for c in 0..nr * nz {
        let vals: Vec<f64> = per_block.iter().map(|b| b[c]).collect();
        let s = crate::observe::BlockStats::from_blocks(&vals);
        psi[c] = if nb > 0 { s.mean } else { 0.0 };
        se[c] = s.stderr;
    }
    let top_flux_sigmas = (0..nr)
        .map(|i| {
            let c = (nz - 1) * nr + i;
            if se[c] > 0.0 {
                psi[c].abs() / se[c]
            } else {
                0.0
            }
        })
        .fold(0.0, f64::max);
    let continuity = continuity(mer, &per_block);
    let mut cells = roll_cells(&psi, &se, nr, nz);
    let strongest = cells.first().map_or(1.0, |c| c.2.abs());
    let mut out: Vec<RollCell> = cells
        .drain(..)
        .map(|(area, at, peak)| RollCell {
            top_flows: if peak < 0.0 { "outward" } else { "inward" }.to_string(),
            peak,
            stderr: se[at],
            rho_over_r: ((at % nr) as f64 + 0.5) * cell / radius,
            zeta_over_h: ((at / nr) as f64 + 1.0) * cell / depth,
            area_cells: area,
            strength: peak.abs() / strongest,
        })
        .collect();
    out.sort_by(|a, b| b.strength.total_cmp(&a.strength));
    StreamReport {
        cell,
        nr,
        nz,
        psi,
        psi_stderr: se,
        top_flux_sigmas,
        continuity,
        cells: out,
    }
}

/// Each cell's average of Ψ from the radial flux against Ψ_z from the vertical flux, in
/// each block: `⟨Ψ⟩ = Ψ(ρ_i, ζ_k) + Σ u_ρ w_ζ / Δρ` (the flux below the cell's floor,
/// then each sphere's share of the heights above it) and `⟨Ψ_z⟩ = Ψ_z(ρ_i, ζ) +
/// Σ u_ζ w_ρ / Δζ` (the discs inside the cell, then each sphere's share of the radii
/// beyond it); Ψ_z = −Ψ in a steady bed. Returns the rms over the cells that hold spheres
/// of the blocks' mean of ⟨Ψ⟩ + ⟨Ψ_z⟩ over its error: about 1 where the two agree.
fn continuity(mer: &Meridional, per_block: &[Vec<f64>]) -> f64 {
    let (nr, nz, cell) = (mer.nr, mer.nz, mer.cell);
    let diffs: Vec<Vec<f64>> = mer
        .blocks
        .iter()
        .zip(per_block)
        .map(|(b, psi)| {
            let mut out = vec![0.0; nr * nz];
            for k in 0..nz {
                let mut inside = 0.0;
                for i in 0..nr {
                    let c = k * nr + i;
                    let below = if k > 0 { psi[c - nr] } else { 0.0 };
                    let radial = below + b[c][3] / cell;
                    let vertical = inside + b[c][4] / cell;
                    inside += b[c][1] / cell;
                    out[c] = radial + vertical;
                }
            }
            out
        })
        .collect();
    let (mut sum, mut count) = (0.0, 0usize);
    for c in 0..nr * nz {
        if mer.blocks.iter().all(|b| b[c][2] == 0.0) {
            continue;
        }
        let vals: Vec<f64> = diffs.iter().map(|d| d[c]).collect();
        let s = crate::observe::BlockStats::from_blocks(&vals);
        if s.stderr > 0.0 {
            sum += (s.mean / s.stderr).powi(2);
            count += 1;
        }
    }
    if count > 0 {
        (sum / count as f64).sqrt()
    } else {
        f64::NAN
    }
}

/// Regions of one sign beyond two errors (4-connected), kept when their extremum lies
/// beyond four: (cells, index of the extremum, Ψ there), strongest first.
fn roll_cells(psi: &[f64], se: &[f64], nr: usize, nz: usize) -> Vec<(usize, usize, f64)> {
    let sign = |c: usize| -> i8 {
        if se[c].is_nan() || se[c] <= 0.0 || psi[c].abs() <= 2.0 * se[c] {
            0
        } else if psi[c] > 0.0 {
            1
        } else {
            -1
        }
    };
    let mut seen = vec![false; nr * nz];
    let mut out = Vec::new();
    for start in 0..nr * nz {
        let s = sign(start);
        if s == 0 || seen[start] {
            continue;
        }
        let (mut stack, mut area, mut best) = (vec![start], 0, start);
        seen[start] = true;
        while let Some(c) = stack.pop() {
            area += 1;
            if psi[c].abs() > psi[best].abs() {
                best = c;
            }
            let (i, k) = (c % nr, c / nr);
            let mut near = Vec::with_capacity(4);
            if i > 0 {
                near.push(c - 1);
            }
            if i + 1 < nr {
                near.push(c + 1);
            }
            if k > 0 {
                near.push(c - nr);
            }
            if k + 1 < nz {
                near.push(c + nr);
            }
            for d in near {
                if !seen[d] && sign(d) == s {
                    seen[d] = true;
                    stack.push(d);
                }
            }
        }
        if psi[best].abs() > 4.0 * se[best] {
            out.push((area, best, psi[best]));
        }
    }
    out.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::meridional::SUMS;

    fn noise(k: usize) -> f64 {
        // A deterministic stand-in for white noise, uniform on [−½, ½): splitmix64.
        let mut x = (k as u64).wrapping_add(0x9E37_79B9_7F4A_7C15);
        x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        x ^= x >> 31;
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }

    #[test]
    fn segments_hold_whole_drive_periods_when_they_can() {
        // 20 Hz at 1 ms: 50 samples a period; 6000 samples hold 8 segments of 15
        // periods, made even (f/2 on a bin): 14.
        assert_eq!(segment_length(6000, 20.0, 0.001), 700);
        // 25.5 Hz is no whole number of samples: a power of two.
        assert_eq!(segment_length(6000, 25.5, 0.001), 512);
        let x: Vec<C> = (0..12)
            .map(|k| C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let mut y = x.clone();
        transform(&mut y);
        let x0: C = x.iter().sum();
        assert!((y[0] - x0).norm() < 1e-12);
    }

    #[test]
    fn reports_with_nan_errors_read_back() {
        // One block: no errors, NaN, written as null.
        let mut mer = rolls(0.1, 0.04, |z| (std::f64::consts::PI * z / 0.04).sin());
        mer.blocks.truncate(1);
        let s = stream(&mer, 0.1, 0.04);
        assert!(s.psi_stderr.iter().all(|e| e.is_nan()));
        let back: StreamReport = serde_json::from_str(&serde_json::to_string(&s).unwrap()).unwrap();
        assert!(back.psi_stderr.iter().all(|e| e.is_nan()) && back.continuity.is_nan());
        let z: Vec<C> = (0..4096)
            .map(|k| C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let (p, _) = persistent(&z, 1);
        let text = serde_json::to_string(&p).unwrap();
        let back: Persistent = serde_json::from_str(&text).unwrap();
        assert!(back.stderr.is_nan(), "{text}");
    }

    #[test]
    fn the_fft_is_the_dft() {
        let x: Vec<C> = (0..16)
            .map(|k| C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let mut y = x.clone();
        fft(&mut y);
        for (k, yk) in y.iter().enumerate() {
            let d: C = x
                .iter()
                .enumerate()
                .map(|(n, v)| {
                    v * C::from_polar(1.0, -std::f64::consts::TAU * (k * n) as f64 / 16.0)
                })
                .sum();
            assert!((d - yk).norm() < 1e-12);
        }
    }

    #[test]
    fn a_travelling_wave_peaks_at_its_frequency_with_its_direction_and_amplitude() {
        // h = A cos(mθ − 2πft) has a_m = (A/2) e^{−2πift}: counter-clockwise at f > 0.
        let (a, f, dt, m) = (0.004, 37.0, 0.001, 3);
        for sense in [1.0, -1.0] {
            let z: Vec<C> = (0..8192)
                .map(|k| {
                    let t = k as f64 * dt;
                    C::from_polar(0.5 * a, -sense * std::f64::consts::TAU * f * t)
                        + 1e-4 * C::new(noise(2 * k), noise(2 * k + 1))
                })
                .collect();
            let (fr, p, se) = spectrum(&z, dt, 1024);
            let pk = peaks(&fr, &p, &se, m, 20.0)[0];
            let df = fr[1] - fr[0];
            assert!(
                (pk.frequency_hz - sense * f).abs() <= df,
                "{}",
                pk.frequency_hz
            );
            assert!(pk.resolved);
            assert!((pk.amplitude - a).abs() < 0.05 * a, "{}", pk.amplitude);
            assert!((pk.asymmetry - sense).abs() < 1e-3, "{pk:?}");
            let speed = sense * std::f64::consts::TAU * f / m as f64;
            assert!(
                (pk.pattern_speed_rad_s - speed).abs() <= std::f64::consts::TAU * df / m as f64
            );
            assert!(!pk.locked_to_orbit);
            // ∫P df is the mean square.
            let total: f64 = p.iter().sum::<f64>() * df;
            assert!((total - 0.25 * a * a).abs() < 0.02 * 0.25 * a * a);
        }
    }

    #[test]
    fn a_standing_wave_has_equal_peaks_and_noise_alone_none() {
        let (f, dt) = (12.0, 0.002);
        let standing: Vec<C> = (0..8192)
            .map(|k| C::new((std::f64::consts::TAU * f * k as f64 * dt).cos(), 0.0))
            .collect();
        let (fr, p, se) = spectrum(&standing, dt, 512);
        let pk = peaks(&fr, &p, &se, 2, 40.0)[0];
        assert!((pk.frequency_hz.abs() - f).abs() <= fr[1] - fr[0]);
        assert!(pk.asymmetry.abs() < 1e-9, "{}", pk.asymmetry);
        let white: Vec<C> = (0..8192)
            .map(|k| C::new(noise(2 * k), noise(2 * k + 1)))
            .collect();
        let (fr, p, se) = spectrum(&white, dt, 512);
        let pk = peaks(&fr, &p, &se, 2, 40.0)[0];
        assert!(!pk.resolved, "{pk:?}");
        // A travelling wave in that noise: resolved at twice the amplitude floor, not at
        // half of it (on a bin: f = 40 df).
        let floor = amplitude_floor(&fr, &p);
        let f0 = 40.0 / (512.0 * dt);
        for (scale, seen) in [(2.0, true), (0.5, false)] {
            let z: Vec<C> = white
                .iter()
                .enumerate()
                .map(|(k, w)| {
                    w + C::from_polar(
                        0.5 * scale * floor,
                        -std::f64::consts::TAU * f0 * k as f64 * dt,
                    )
                })
                .collect();
            let (fr, p, se) = spectrum(&z, dt, 512);
            let found = peaks(&fr, &p, &se, 2, 40.0)
                .iter()
                .any(|q| q.resolved && (q.frequency_hz - f0).abs() < 1e-9);
            assert_eq!(found, seen, "a wave of {scale} floors");
        }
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

    /// Blocks of a steady flow Ψ = sin(πρ/R) g(ζ), with a little noise on the radial
    /// flux: per sample, a cell's Σu_ρ is Δρ times the rise over it of Ψ averaged over the
    /// cell's radii, its Σu_ζ −Δζ times the rise across it of Ψ averaged over its heights,
    /// and the weighted sums bring each to the cell's average of Ψ.
    fn rolls(radius: f64, height: f64, g: impl Fn(f64) -> f64) -> Meridional {
        let mut mer = Meridional::new(0.01, radius, height);
        let (nr, nz, cell) = (mer.nr, mer.nz, mer.cell);
        let psi = |rho: f64, z: f64| (std::f64::consts::PI * rho / radius).sin() * g(z);
        // Midpoint averages over a cell's radii (at height z), heights (at radius ρ), both.
        let q = 16;
        let mid = |j: usize| (j as f64 + 0.5) / q as f64 * cell;
        let over_radii = |i: usize, z: f64| {
            (0..q)
                .map(|j| psi(i as f64 * cell + mid(j), z))
                .sum::<f64>()
                / q as f64
        };
        let over_heights = |rho: f64, k: usize| {
            (0..q)
                .map(|j| psi(rho, k as f64 * cell + mid(j)))
                .sum::<f64>()
                / q as f64
        };
        let over_cell = |i: usize, k: usize| {
            (0..q)
                .map(|j| over_radii(i, k as f64 * cell + mid(j)))
                .sum::<f64>()
                / q as f64
        };
        for b in 0..20 {
            let mut block = vec![[0.0; SUMS]; nr * nz];
            for k in 0..nz {
                for i in 0..nr {
                    let (z0, z1) = (k as f64 * cell, (k + 1) as f64 * cell);
                    let (r0, r1) = (i as f64 * cell, (i + 1) as f64 * cell);
                    let c = over_cell(i, k);
                    block[k * nr + i] = [
                        cell * (over_radii(i, z1) - over_radii(i, z0))
                            + 0.005 * noise(b * 1000 + k * nr + i),
                        -cell * (over_heights(r1, k) - over_heights(r0, k)),
                        10.0,
                        cell * (c - over_radii(i, z0)),
                        cell * (over_heights(r0, k) - c),
                    ];
                }
            }
            mer.blocks.push(block);
        }
        mer
    }

    #[test]
    fn one_roll_gives_one_cell_of_the_right_sense_and_mass_balance() {
        let (radius, height) = (0.1, 0.04);
        let pi = std::f64::consts::PI;
        // Outward below, inward on top: Ψ > 0.
        let s = stream(
            &rolls(radius, height, |z| 50.0 * (pi * z / height).sin()),
            radius,
            height,
        );
        assert_eq!(s.cells.len(), 1, "{:?}", s.cells);
        let c = &s.cells[0];
        assert_eq!(c.top_flows, "inward");
        assert!((c.peak - 50.0).abs() < 1.0, "{}", c.peak);
        assert!((c.rho_over_r - 0.5).abs() < 0.06 && (c.zeta_over_h - 0.5).abs() < 0.07);
        assert!(s.top_flux_sigmas < 5.0, "{}", s.top_flux_sigmas);
        // The vertical flux tells the same Ψ within the noise; without it, it does not.
        assert!(s.continuity < 2.0, "{}", s.continuity);
        let mut flat = rolls(radius, height, |z| 50.0 * (pi * z / height).sin());
        flat.blocks
            .iter_mut()
            .flatten()
            .for_each(|c| (c[1], c[4]) = (0.0, 0.0));
        assert!(stream(&flat, radius, height).continuity > 20.0);
        // A weaker counter-roll stacked above it: found, ranked second, outward on top.
        let stacked = |z: f64| {
            let x = (2.0 * pi * z / height).sin();
            if x > 0.0 { 50.0 * x } else { 10.0 * x }
        };
        let s = stream(&rolls(radius, height, stacked), radius, height);
        assert_eq!(s.cells.len(), 2, "{:?}", s.cells);
        assert_eq!(s.cells[0].top_flows, "inward");
        assert_eq!(s.cells[1].top_flows, "outward");
        assert!((s.cells[1].strength - 0.2).abs() < 0.02 && s.cells[1].zeta_over_h > 0.5);
    }
}
