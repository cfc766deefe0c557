//! `sin` and `cos` of one angle at once, for the wall kinematics: the moving-wall root
//! searches evaluate the pan's pose several times per prediction, and glibc's `sincos`
//! (about 140 instructions a call, callgrind) was a tenth of the pan's event cost.
//!
//! Method (Cody–Waite reduction, then the minimax kernels of fdlibm's `k_sin.c` and
//! `k_cos.c`, whose polynomial error is below 2⁻⁵⁸ on `[−π/4, π/4]`):
//! `x = k·π/2 + r` with `π/2` split into two 33-bit parts and a tail, so that `k·P1` and
//! `k·P2` are exact for `|k| < 2²⁰`; the reduced `r` then carries an absolute error of
//! about one ulp of `r` plus `|k|·2⁻¹²⁰`. Error bound of the result: a few 1e-16 absolute
//! (the unit test checks ≤ 2.3e-16 against the correctly rounded library functions over
//! `|x| ≤ 10⁶`). Beyond `|x| = 2²⁰·π/2` (ωt after hours of simulated time at 55 Hz) it
//! falls back to the library.

/// π/2 = P1 + P2 + P3 (+ ~8.5e-32): P1, P2 carry 33 significant bits each.
const P1: f64 = 1.570_796_326_734_125_6;
const P2: f64 = 6.077_100_506_303_966e-11;
const P3: f64 = 2.022_266_248_795_950_6e-21;
const K_MAX: f64 = 1_048_576.0;
const ROUND_SHIFT: f64 = 6_755_399_441_055_744.0;

const S1: f64 = -1.666_666_666_666_663_2e-1;
const S2: f64 = 8.333_333_333_322_49e-3;
const S3: f64 = -1.984_126_982_985_795e-4;
const S4: f64 = 2.755_731_370_707_006_8e-6;
const S5: f64 = -2.505_076_025_340_686_3e-8;
const S6: f64 = 1.589_690_995_211_55e-10;

const C1: f64 = 4.166_666_666_666_66e-2;
const C2: f64 = -1.388_888_888_887_411e-3;
const C3: f64 = 2.480_158_728_947_673e-5;
const C4: f64 = -2.755_731_435_139_066_3e-7;
const C5: f64 = 2.087_572_321_298_175e-9;
const C6: f64 = -1.135_964_755_778_819_5e-11;

/// `(sin x, cos x)`.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    let q = x * std::f64::consts::FRAC_2_PI;
    if q.is_nan() || q.abs() >= K_MAX {
        // Huge, infinite or NaN arguments: the library handles them.
        return x.sin_cos();
    }
    // Round to nearest by the 1.5·2⁵² shift: `f64::round` is a library call on baseline
    // x86-64 (no SSE4.1).
    let k = (q + ROUND_SHIFT) - ROUND_SHIFT;
    let r = ((x - k * P1) - k * P2) - k * P3;
    let (s, c) = kernel(r);
    match (k as i64) & 3 {
        0 => (s, c),
        1 => (c, -s),
        2 => (-s, -c),
        _ => (-c, s),
    }
}

/// `(sin r, cos r)` for `|r| ≤ π/4` (plus round-off).
#[inline(always)]
fn kernel(r: f64) -> (f64, f64) {
    let z = r * r;
    let sin_poly = S2 + z * (S3 + z * (S4 + z * (S5 + z * S6)));
    let s = r + r * z * (S1 + z * sin_poly);
    let cos_poly = C1 + z * (C2 + z * (C3 + z * (C4 + z * (C5 + z * C6))));
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    // `(1 − w) − hz` recovers the rounding of `1 − z/2` (fdlibm's kernel cos).
    let c = w + (((1.0 - w) - hz) + z * z * cos_poly);
    (s, c)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand_core::{Rng, SeedableRng};
    use rand_xoshiro::Xoshiro256PlusPlus;

    #[test]
    fn agrees_with_the_library_to_a_few_ulps() {
        let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
        let mut worst: f64 = 0.0;
        for k in 0..200_000 {
            let u = (rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            // Spread over magnitudes: 1e-3 … 1e6, both signs.
            let x = (2.0 * u - 1.0) * 10f64.powi(k % 10 - 3);
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            worst = worst.max((s - s0).abs()).max((c - c0).abs());
        }
        assert!(worst <= 2.3e-16, "worst absolute error {worst:e}");
    }

    #[test]
    fn quadrant_boundaries_and_special_values() {
        for k in -8..=8 {
            let x = k as f64 * std::f64::consts::FRAC_PI_2;
            let (s, c) = sin_cos(x);
            let (s0, c0) = x.sin_cos();
            assert!(
                (s - s0).abs() <= 2.3e-16 && (c - c0).abs() <= 2.3e-16,
                "{x}"
            );
        }
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        assert!(sin_cos(f64::NAN).0.is_nan());
        let big = 1e9;
        assert_eq!(sin_cos(big), big.sin_cos());
    }
}
