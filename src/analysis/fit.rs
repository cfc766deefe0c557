//! Weighted least squares of a measured quantity against the phase shift:
//! `y(α) = a + b sin α + c cos α = a + A sin(α + φ)`, with `A = √(b² + c²)` and
//! `φ = atan2(c, b)`. A pure `−sin α` has `b < 0, c = 0`, i.e. `φ = 180°`; a curve that
//! lags another by δ (the same features at α larger by δ) has its φ smaller by δ, so
//! `−cos α = −sin(α + 90°)` *leads* `−sin α` by 90°.
//!
//! Solved with faer's QR least squares on the rows scaled by 1/σᵢ; the parameter
//! covariance is `(AᵀWA)⁻¹` (Cholesky), and the errors of A and φ follow from it to first
//! order. With χ²/dof above 1 the covariance is scaled by it (the scatter, not the block
//! errors alone, sets the uncertainty).

use anyhow::{Result, bail};
use faer::Side;
use faer::linalg::solvers::Solve;
use faer::prelude::*;

/// Result of a sinusoid fit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SineFit {
    pub offset: f64,
    pub sin: f64,
    pub cos: f64,
    /// Amplitude `A` and its standard error.
    pub amplitude: f64,
    pub amplitude_err: f64,
    /// Phase `φ` in degrees, in (−180, 180], and its standard error.
    pub phase_deg: f64,
    pub phase_err_deg: f64,
    pub offset_err: f64,
    /// χ² per degree of freedom of the weighted fit.
    pub chi2_dof: f64,
}

impl SineFit {
    pub fn at(&self, alpha_deg: f64) -> f64 {
        let a = alpha_deg.to_radians();
        self.offset + self.sin * a.sin() + self.cos * a.cos()
    }
}

/// Fit `(α in degrees, y, σ_y)` points; needs at least four with positive σ.
pub fn fit_sine(points: &[(f64, f64, f64)]) -> Result<SineFit> {
    let pts: Vec<_> = points
        .iter()
        .copied()
        .filter(|&(a, y, s)| a.is_finite() && y.is_finite() && s > 0.0 && s.is_finite())
        .collect();
    let m = pts.len();
    if m < 4 {
        bail!("a sinusoid fit needs at least 4 points with errors, got {m}");
    }
    let design = Mat::from_fn(m, 3, |i, j| {
        let (a, _, s) = pts[i];
        let a = a.to_radians();
        [1.0, a.sin(), a.cos()][j] / s
    });
    let rhs = Mat::from_fn(m, 1, |i, _| pts[i].1 / pts[i].2);
    let x = design.qr().solve_lstsq(&rhs);
    let (a0, b, c) = (x[(0, 0)], x[(1, 0)], x[(2, 0)]);
    let chi2: f64 = (0..m)
        .map(|i| {
            let r = (0..3).map(|j| design[(i, j)] * x[(j, 0)]).sum::<f64>() - rhs[(i, 0)];
            r * r
        })
        .sum();
    let dof = (m - 3).max(1) as f64;
    let chi2_dof = chi2 / dof;
    let normal = design.transpose() * &design;
    let Ok(llt) = normal.llt(Side::Lower) else {
        bail!("the phase shifts do not determine a sinusoid (singular normal matrix)");
    };
    let cov = llt.solve(Mat::<f64>::identity(3, 3)) * Scale(chi2_dof.max(1.0));
    let amplitude = b.hypot(c);
    // dA = (b db + c dc)/A, dφ = (b dc − c db)/A².
    let (vb, vc, vbc) = (cov[(1, 1)], cov[(2, 2)], cov[(1, 2)]);
    let (amp_var, phase_var) = if amplitude > 0.0 {
        let a2 = amplitude * amplitude;
        (
            (b * b * vb + c * c * vc + 2.0 * b * c * vbc) / a2,
            (b * b * vc + c * c * vb - 2.0 * b * c * vbc) / (a2 * a2),
        )
    } else {
        (vb.max(vc), f64::INFINITY)
    };
    Ok(SineFit {
        offset: a0,
        sin: b,
        cos: c,
        amplitude,
        amplitude_err: amp_var.max(0.0).sqrt(),
        phase_deg: c.atan2(b).to_degrees(),
        phase_err_deg: phase_var.max(0.0).sqrt().to_degrees(),
        offset_err: cov[(0, 0)].max(0.0).sqrt(),
        chi2_dof,
    })
}

pub use crate::observe::angle::phase_difference;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_known_sinusoid_and_its_phase() {
        // y = 0.3 − 2 sin α exactly: φ = 180°.
        let pts: Vec<_> = (0..20)
            .map(|k| {
                let a = 18.0 * k as f64;
                (a, 0.3 - 2.0 * a.to_radians().sin(), 0.01)
            })
            .collect();
        let f = fit_sine(&pts).unwrap();
        assert!((f.offset - 0.3).abs() < 1e-12 && (f.amplitude - 2.0).abs() < 1e-12);
        assert!((f.phase_deg.abs() - 180.0).abs() < 1e-9, "{}", f.phase_deg);
        assert!(f.chi2_dof < 1e-20);
        // −sin(α − 90°) = cos α lags −sin α by 90°: its phase is 90° smaller; −cos α
        // leads by 90°.
        let with = |y: fn(f64) -> f64| {
            let p: Vec<_> = pts
                .iter()
                .map(|&(a, _, s)| (a, y(a.to_radians()), s))
                .collect();
            fit_sine(&p).unwrap().phase_deg
        };
        assert!((phase_difference(with(f64::cos), f.phase_deg) + 90.0).abs() < 1e-9);
        assert!((phase_difference(with(|a| -a.cos()), f.phase_deg) - 90.0).abs() < 1e-9);
        // Errors scale with the data errors: 1% noise-free data has tiny ones.
        assert!(f.amplitude_err < 0.01 && f.phase_err_deg < 1.0);
        assert!(fit_sine(&pts[..3]).is_err());
    }

    #[test]
    fn phase_differences_fold() {
        assert_eq!(phase_difference(170.0, -170.0), -20.0);
        assert_eq!(phase_difference(-90.0, 180.0), 90.0);
    }
}
