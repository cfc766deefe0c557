//! Block averages: the mean of block means and its standard error.
//!
//! Samples within a block are correlated; block means far apart in time are nearly
//! independent, so `stderr = sd(block means)/√(blocks)` is an honest error bar when blocks
//! are longer than the correlation time.

use serde::Serialize;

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_stderr() {
        let s = BlockStats::from_blocks(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(s.mean, 2.5);
        // Sample variance 5/3 over 4 blocks.
        assert!((s.stderr - (5.0f64 / 12.0).sqrt()).abs() < 1e-15);
    }
}
