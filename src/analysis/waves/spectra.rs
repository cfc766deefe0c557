//! Spectral tools of the open question: Welch's estimate of a complex series' power
//! spectrum (Hann-windowed segments, each bin's error from their spread), the FFT it
//! runs on, and the peaks away from f = 0 against their local noise floors.

use num_complex::Complex64 as C;
use serde::{Deserialize, Serialize};

use super::{RESOLVED, null_as_nan};

/// A spectral peak must also exceed this many floors (≈ 500 bins each ask a chance).
const PEAK_OVER_FLOOR: f64 = 4.0;
/// Bins about f = 0 left out of the floor and the peak search (Hann's main lobe).
const NEAR_ZERO: usize = 3;
/// Bins on each side of a peak whose median is its floor.
const FLOOR_REACH: usize = 16;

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

/// The segment of the spectra: at least 8 fit into `t` samples. When a drive period is
/// a whole number of samples, the longest whole number of periods, so that f_drive and
/// its harmonics and half (f/2, when the periods are even) fall on bins; else the longest
/// power of two. 0 below 64 samples.
pub(super) fn segment_length(t: usize, drive_hz: f64, dt: f64) -> usize {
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
pub(super) fn fft(x: &mut [C]) {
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
pub(super) fn peaks(f: &[f64], p: &[f64], se: &[f64], m: usize, drive_hz: f64) -> Vec<Peak> {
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
pub(super) fn amplitude_floor(f: &[f64], p: &[f64]) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::super::noise;
    use super::*;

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
}
