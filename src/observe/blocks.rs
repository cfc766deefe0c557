//! Block averages: the mean of block means and its standard error.
//!
//! Samples within a block are correlated; block means far apart in time are nearly
//! independent, so `stderr = sd(block means)/√(blocks)` is an honest error bar when blocks
//! are longer than the correlation time.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BlockStats {
    pub mean: f64,
    pub stderr: f64,
    pub blocks: usize,
}

impl BlockStats {
    pub fn from_blocks(values: &[f64]) -> BlockStats {
        let n = values.len();
        if n == 0 {
            return BlockStats {
                mean: f64::NAN,
                stderr: f64::NAN,
                blocks: 0,
            };
        }
        let mean = values.iter().sum::<f64>() / n as f64;
        let stderr = if n < 2 {
            f64::NAN
        } else {
            let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
            (var / n as f64).sqrt()
        };
        BlockStats {
            mean,
            stderr,
            blocks: n,
        }
    }
}

/// How far a block series moved between the two halves of its span: the second half's
/// mean less the first's, and the standard error of that difference from the halves'
/// own block errors (independent halves: the errors add in quadrature).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Drift {
    pub change: f64,
    pub stderr: f64,
}

/// A drift larger than this many of its standard errors is not steady. With 10 blocks a
/// half, a steady series passes a two-sided test at 3 errors about 99% of the time
/// (Student's t with about 18 degrees of freedom), so that a table of hundreds of points
/// flags few steady runs while a spin-up that moves the mean by several errors is caught.
pub const STEADY_WITHIN: f64 = 3.0;

impl Drift {
    /// The drift of `blocks` (in time order) between its first and its second half (the
    /// middle block of an odd count in neither); `None` with fewer than 4 blocks, where a
    /// half has no error.
    pub fn of(blocks: &[f64]) -> Option<Drift> {
        let half = blocks.len() / 2;
        if half < 2 {
            return None;
        }
        let first = BlockStats::from_blocks(&blocks[..half]);
        let second = BlockStats::from_blocks(&blocks[blocks.len() - half..]);
        Some(Drift {
            change: second.mean - first.mean,
            stderr: first.stderr.hypot(second.stderr),
        })
    }

    /// Whether the halves agree within [`STEADY_WITHIN`] errors (a series that does not
    /// move at all, error 0, agrees).
    pub fn steady(&self) -> bool {
        self.change.abs() <= STEADY_WITHIN * self.stderr
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_drift_compares_the_halves_within_their_errors() {
        // Noise about a constant: steady. The same noise on a ramp of 10 errors: not.
        let noise = [0.1, -0.2, 0.15, -0.05, 0.0, 0.2, -0.1, -0.15, 0.05, 0.0];
        let flat = Drift::of(&noise).unwrap();
        assert!(flat.steady(), "{flat:?}");
        let ramp: Vec<f64> = noise
            .iter()
            .enumerate()
            .map(|(k, x)| x + 0.1 * k as f64)
            .collect();
        let d = Drift::of(&ramp).unwrap();
        assert!((d.change - (0.5 + flat.change)).abs() < 1e-12, "{d:?}");
        assert!(!d.steady(), "{d:?}");
        // An odd count leaves the middle block out; too few blocks give no verdict.
        assert_eq!(Drift::of(&[1.0, 2.0, 9.0, 3.0, 4.0]).unwrap().change, 2.0);
        assert!(Drift::of(&[1.0, 2.0, 3.0]).is_none());
        assert!(Drift::of(&[5.0; 6]).unwrap().steady());
    }

    #[test]
    fn mean_and_stderr() {
        let s = BlockStats::from_blocks(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.mean, 2.5);
        // Sample variance 5/3 over 4 blocks.
        assert!((s.stderr - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
    }
}
