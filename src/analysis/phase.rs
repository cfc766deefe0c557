//! Numbers of the phase diagram that the paper's claims are checked against: sinusoid
//! fits of ω_t(α) and ω_r(α) at each f, the onset and gas frequencies at each α, and the
//! onset model of Sec. V (Eq. 16, f_c(α) = f_min / √|cos α|, its one constant fitted to
//! the measured minimum onset).

use serde_json::{Value, json};

use super::fit::{SineFit, fit_sine, phase_difference};
use super::phase_row::PhaseRow;
use super::state::FlowState;

/// Fits at one frequency.
#[derive(Clone, Copy, Debug)]
pub struct FrequencyFit {
    pub frequency_hz: f64,
    pub omega_t: SineFit,
    pub omega_r: SineFit,
    /// How far ω_r lags ω_t (degrees; positive: ω_r's features come at larger α).
    pub lag_deg: f64,
}

fn frequencies(rows: &[PhaseRow]) -> Vec<f64> {
    let mut fs: Vec<f64> = rows.iter().map(|r| r.frequency_hz).collect();
    fs.sort_by(f64::total_cmp);
    fs.dedup();
    fs
}

fn alphas(rows: &[PhaseRow]) -> Vec<f64> {
    let mut a: Vec<f64> = rows.iter().map(|r| r.alpha_deg).collect();
    a.sort_by(f64::total_cmp);
    a.dedup();
    a
}

fn is_toroidal(s: FlowState) -> bool {
    matches!(s, FlowState::ToroidalInward | FlowState::ToroidalOutward)
}

/// Fits at every frequency with at least `min_points` phase shifts.
pub fn frequency_fits(rows: &[PhaseRow], min_points: usize) -> Vec<FrequencyFit> {
    frequencies(rows)
        .into_iter()
        .filter_map(|f| {
            let at: Vec<&PhaseRow> = rows.iter().filter(|r| r.frequency_hz == f).collect();
            if at.len() < min_points {
                return None;
            }
            let t: Vec<_> = at
                .iter()
                .map(|r| (r.alpha_deg, r.omega_t.mean, r.omega_t.stderr))
                .collect();
            let r: Vec<_> = at
                .iter()
                .map(|r| (r.alpha_deg, r.omega_r.mean, r.omega_r.stderr))
                .collect();
            let (ft, fr) = (fit_sine(&t).ok()?, fit_sine(&r).ok()?);
            Some(FrequencyFit {
                frequency_hz: f,
                omega_t: ft,
                omega_r: fr,
                lag_deg: phase_difference(ft.phase_deg, fr.phase_deg),
            })
        })
        .collect()
}

/// Lowest frequency at each α with a state satisfying `pred` (None if none does).
pub fn lowest_frequency(
    rows: &[PhaseRow],
    pred: impl Fn(FlowState) -> bool,
) -> Vec<(f64, Option<f64>)> {
    alphas(rows)
        .into_iter()
        .map(|a| {
            let f = rows
                .iter()
                .filter(|r| r.alpha_deg == a && pred(r.state))
                .map(|r| r.frequency_hz)
                .fold(None, |m: Option<f64>, f| Some(m.map_or(f, |m| m.min(f))));
            (a, f)
        })
        .collect()
}

/// Onset of the roll at each α: the lowest f with a toroidal state that is toroidal at
/// the next frequency of the grid too (an isolated roll below a heap is not an onset:
/// the 5 Hz bed creeps, see `analysis::state`).
pub fn onset(rows: &[PhaseRow]) -> Vec<(f64, Option<f64>)> {
    let fs = frequencies(rows);
    let state = |a: f64, f: f64| {
        rows.iter()
            .find(|r| r.alpha_deg == a && r.frequency_hz == f)
            .map(|r| r.state)
    };
    alphas(rows)
        .into_iter()
        .map(|a| {
            let f = fs.iter().enumerate().find_map(|(k, &f)| {
                let here = state(a, f).is_some_and(is_toroidal);
                let next = fs
                    .get(k + 1)
                    .is_none_or(|&g| state(a, g).is_some_and(is_toroidal));
                (here && next).then_some(f)
            });
            (a, f)
        })
        .collect()
}

/// Where the tangential flow reverses at each frequency: the phase shifts at which ω_t
/// changes sign, interpolated linearly between neighbouring grid points (the grid wraps
/// at 360°). Returned as (f, rising, falling): ω_t goes from against (< 0) to with (> 0)
/// at the rising crossings and back at the falling ones.
pub fn tangential_reversals(rows: &[PhaseRow]) -> Vec<(f64, Vec<f64>, Vec<f64>)> {
    frequencies(rows)
        .into_iter()
        .map(|f| {
            let mut at: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.frequency_hz == f)
                .map(|r| (r.alpha_deg, r.omega_t.mean))
                .collect();
            at.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (mut rising, mut falling) = (Vec::new(), Vec::new());
            for k in 0..at.len() {
                let (a0, w0) = at[k];
                let (mut a1, w1) = at[(k + 1) % at.len()];
                if k + 1 == at.len() {
                    a1 += 360.0;
                }
                if at.len() > 1 && (w0 < 0.0) != (w1 < 0.0) && w0 != w1 {
                    let a = (a0 + (a1 - a0) * w0 / (w0 - w1)).rem_euclid(360.0);
                    if w1 > w0 {
                        rising.push(a)
                    } else {
                        falling.push(a)
                    }
                }
            }
            (f, rising, falling)
        })
        .collect()
}

/// Eq. 16 with its constant set by the measured minimum onset `f_min`.
pub fn model_onset(f_min: f64, alpha_deg: f64) -> f64 {
    f_min / alpha_deg.to_radians().cos().abs().sqrt()
}

/// Eq. 16's constant fitted to measured onsets: `f_c(α) = K / √|cos α|`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModelFit {
    pub k_hz: f64,
    /// Standard error of `k_hz`, scaled up by √(χ²/dof) when the points scatter more than
    /// their errors say (never down).
    pub k_err_hz: f64,
    pub chi2_dof: f64,
    pub points: usize,
}

/// Weighted least squares of Eq. 16 over `(α in degrees, f_c, σ_f)` points: one
/// parameter, so the normal equation is solved in closed form,
/// `K = Σ f g / σ² ÷ Σ g² / σ²` with `g = 1/√|cos α|`. Points with a non-positive error,
/// or where the model is singular (|cos α| ≤ 1e-9), are left out; `None` with none left.
pub fn fit_model_constant(points: &[(f64, f64, f64)]) -> Option<ModelFit> {
    let used: Vec<(f64, f64, f64)> = points
        .iter()
        .filter(|p| p.2 > 0.0 && p.1.is_finite())
        .map(|&(a, f, s)| (a.to_radians().cos().abs(), f, s))
        // cos 90° is 6e-17 in floating point, not 0: the model is singular there.
        .filter(|p| p.0 > 1e-9)
        .map(|(c, f, s)| (c.sqrt().recip(), f, s))
        .collect();
    if used.is_empty() {
        return None;
    }
    let sgg: f64 = used.iter().map(|(g, _, s)| g * g / (s * s)).sum();
    let sfg: f64 = used.iter().map(|(g, f, s)| f * g / (s * s)).sum();
    let k = sfg / sgg;
    let chi2: f64 = used.iter().map(|(g, f, s)| ((f - k * g) / s).powi(2)).sum();
    let dof = used.len().saturating_sub(1);
    let chi2_dof = if dof > 0 { chi2 / dof as f64 } else { 0.0 };
    Some(ModelFit {
        k_hz: k,
        k_err_hz: sgg.recip().sqrt() * chi2_dof.max(1.0).sqrt(),
        chi2_dof,
        points: used.len(),
    })
}

/// Everything the report's claim table needs, as JSON. A table of replicated points is
/// read with its errors pooled by regime (`analysis::replicas`), and says so.
pub fn summary(rows: &[PhaseRow]) -> Value {
    let ratios = super::replicas::regime_ratios(rows);
    let pooled;
    let (rows, errors) = if ratios.is_empty() {
        (rows, "block errors of each run")
    } else {
        pooled = super::replicas::pooled(rows);
        (
            &pooled[..],
            "replicas' spread pooled by frequency and state class",
        )
    };
    let fits = frequency_fits(rows, 12);
    let onsets = onset(rows);
    let gas = lowest_frequency(rows, |s| s == FlowState::Gas);
    let f_min = onsets
        .iter()
        .filter_map(|&(a, f)| f.map(|f| (a, f)))
        .min_by(|x, y| x.1.total_cmp(&y.1));
    let lowest_toroidal_f = f_min.map(|x| x.1);
    // ω_r at the lowest frequency with a roll: which phase shifts roll there.
    let at_onset: Vec<Value> = lowest_toroidal_f
        .map(|f| {
            rows.iter()
                .filter(|r| r.frequency_hz == f)
                .map(|r| {
                    json!([
                        r.alpha_deg,
                        r.omega_r.mean,
                        r.omega_r.stderr,
                        r.state.name()
                    ])
                })
                .collect()
        })
        .unwrap_or_default();
    // Tangential direction in the experiments' window 10 < f < 20 Hz, 100° < α < 190°.
    let window: Vec<&PhaseRow> = rows
        .iter()
        .filter(|r| r.frequency_hz > 10.0 && r.frequency_hz < 20.0)
        .filter(|r| r.alpha_deg > 100.0 && r.alpha_deg < 190.0)
        .collect();
    let against = window.iter().filter(|r| r.tangential == "against").count();
    let model: Vec<Value> = f_min
        .map(|(_, f)| {
            alphas(rows)
                .into_iter()
                .map(|a| json!([a, model_onset(f, a)]))
                .collect()
        })
        .unwrap_or_default();
    json!({
        "points": rows.len(),
        "errors": errors,
        "replica_ratios": ratios,
        "events": rows.iter().map(|r| r.events).sum::<u64>(),
        "wall_seconds": rows.iter().map(|r| r.wall_seconds).sum::<f64>(),
        "fits": fits.iter().map(|x| json!({
            "frequency_hz": x.frequency_hz,
            "omega_t": {"offset": x.omega_t.offset, "amplitude": x.omega_t.amplitude,
                "amplitude_err": x.omega_t.amplitude_err, "phase_deg": x.omega_t.phase_deg,
                "phase_err_deg": x.omega_t.phase_err_deg, "chi2_dof": x.omega_t.chi2_dof},
            "omega_r": {"offset": x.omega_r.offset, "offset_err": x.omega_r.offset_err,
                "amplitude": x.omega_r.amplitude,
                "amplitude_err": x.omega_r.amplitude_err, "phase_deg": x.omega_r.phase_deg,
                "phase_err_deg": x.omega_r.phase_err_deg, "chi2_dof": x.omega_r.chi2_dof},
            "lag_deg": x.lag_deg,
        })).collect::<Vec<_>>(),
        "onset_by_alpha": onsets.iter().map(|(a, f)| json!([a, f])).collect::<Vec<_>>(),
        "minimum_onset": f_min.map(|(a, f)| json!({"alpha_deg": a, "frequency_hz": f})),
        "roll_at_lowest_onset_frequency": at_onset,
        "gas_by_alpha": gas.iter().map(|(a, f)| json!([a, f])).collect::<Vec<_>>(),
        "tangential_window": {"points": window.len(), "against": against},
        "model_onset_by_alpha": model,
        "tangential_reversals": tangential_reversals(rows)
            .iter()
            .map(|(f, up, down)| json!({"frequency_hz": f, "to_with": up, "to_against": down}))
            .collect::<Vec<_>>(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reversals_interpolate_sign_changes_across_the_wrap() {
        use crate::observe::BlockStats;
        let row = |a: f64, w: f64| PhaseRow {
            frequency_hz: 20.0,
            alpha_deg: a,
            omega_t: BlockStats {
                mean: w,
                stderr: 0.01,
                blocks: 20,
            },
            omega_r: BlockStats {
                mean: 0.0,
                stderr: 0.01,
                blocks: 20,
            },
            bed_height_over_sigma: 2.0,
            bed_height_p95_over_sigma: 3.0,
            layer_depth_over_sigma: 4.0,
            state: FlowState::Heap,
            tangential: "none",
            events: 0,
            wall_seconds: 0.0,
            steadiness: None,
            replicas: None,
        };
        // ω_t = −sin(α − 10°) on a 30° grid: reversals at 10° (to against) and 190° (to with).
        let rows: Vec<_> = (0..12)
            .map(|k| {
                let a = 30.0 * k as f64;
                row(a, -(a - 10.0).to_radians().sin())
            })
            .collect();
        let r = tangential_reversals(&rows);
        assert_eq!(r.len(), 1);
        let (_, up, down) = &r[0];
        assert_eq!((up.len(), down.len()), (1, 1));
        assert!((up[0] - 190.0).abs() < 2.0, "{up:?}");
        assert!((down[0] - 10.0).abs() < 2.0, "{down:?}");
    }

    #[test]
    fn the_model_constant_is_recovered_with_its_error() {
        // Exact points of K = 16 Hz: K back to round-off, error from the points' σ alone.
        let pts: Vec<(f64, f64, f64)> = [0.0, 36.0, 144.0, 180.0, 216.0]
            .iter()
            .map(|&a| (a, model_onset(16.0, a), 0.5))
            .collect();
        let fit = fit_model_constant(&pts).unwrap();
        assert!((fit.k_hz - 16.0).abs() < 1e-12, "{fit:?}");
        assert!(fit.chi2_dof < 1e-20);
        let sgg: f64 = pts
            .iter()
            .map(|p| 1.0 / p.0.to_radians().cos().abs() / 0.25)
            .sum();
        assert!((fit.k_err_hz - sgg.recip().sqrt()).abs() < 1e-12);
        // Scatter beyond the errors widens the error by √(χ²/dof).
        let mut noisy = pts.clone();
        noisy[0].1 += 3.0;
        noisy[3].1 -= 3.0;
        let wide = fit_model_constant(&noisy).unwrap();
        assert!(
            wide.chi2_dof > 1.0 && wide.k_err_hz > fit.k_err_hz * 1.5,
            "{wide:?}"
        );
        // α = 90° (singular) and points without an error are left out.
        assert_eq!(
            fit_model_constant(&[(90.0, 40.0, 0.5), (0.0, 15.0, 0.0)]),
            None
        );
    }

    #[test]
    fn model_onset_is_lowest_where_cos_alpha_is_largest() {
        assert_eq!(model_onset(15.0, 0.0), 15.0);
        assert!((model_onset(15.0, 180.0) - 15.0).abs() < 1e-12);
        assert!((model_onset(15.0, 60.0) - 15.0 * 2f64.sqrt()).abs() < 1e-12);
        assert!(model_onset(15.0, 89.9) > 100.0);
    }
}
