//! Hard-sphere fluid reference: Hansen-Goos equation of state (J. Chem. Phys. 144,
//! 164506 (2016)), contact value and Enskog collision rate (design.md §5).

/// Coefficients b₀…b₇ of the Hansen-Goos fit.
const HG_B: [f64; 8] = [
    9.0,
    -19.0,
    47.0 / 3.0,
    -2.635232,
    -1.265575,
    0.041212,
    0.248245,
    -0.096495,
];

/// Compressibility factor `Z = PV/NkT` of the hard-sphere fluid at packing fraction `eta`:
/// `Z = 8 ln(1−η)/η + Σ bᵢ ηⁱ/(1−η)³`.
pub fn z_hansen_goos(eta: f64) -> f64 {
    let poly: f64 = HG_B.iter().rev().fold(0.0, |acc, &b| acc * eta + b);
    // ln_1p keeps the digits that ln(1 − η) loses at small η (Z − 1 ≈ 4η cancels).
    8.0 * (-eta).ln_1p() / eta + poly / (1.0 - eta).powi(3)
}

/// Contact value of the radial distribution function, `g(σ) = (Z − 1)/(4η)`.
pub fn contact_value(eta: f64) -> f64 {
    (z_hansen_goos(eta) - 1.0) / (4.0 * eta)
}

/// Enskog collision rate per particle, `Γ = 4√π σ² n g(σ) √(kT/m)`, with
/// `n = 6η/(πσ³)`.
pub fn enskog_rate(eta: f64, sigma: f64, kt_over_m: f64) -> f64 {
    let n = 6.0 * eta / (std::f64::consts::PI * sigma.powi(3));
    4.0 * std::f64::consts::PI.sqrt() * sigma * sigma * n * contact_value(eta) * kt_over_m.sqrt()
}

/// Haff's law in collision count (smooth spheres, constant `e`): the temperature after
/// `c` collisions per particle, `T₀ exp[−(1−e²) κ c/3]`, with `κ = 1 + a₂/4` and the
/// Sonine coefficient of van Noije & Ernst (1998).
pub fn haff_temperature(t0: f64, e: f64, c: f64) -> f64 {
    let a2 = 16.0 * (1.0 - e) * (1.0 - 2.0 * e * e) / (81.0 - 17.0 * e + 30.0 * e * e * (1.0 - e));
    let kappa = 1.0 + a2 / 4.0;
    t0 * (-(1.0 - e * e) * kappa * c / 3.0).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hansen_goos_matches_published_table() {
        // design.md §5, from the paper's Table.
        for (eta, z) in [
            (0.1, 1.52165),
            (0.2, 2.40939),
            (0.3, 3.98388),
            (0.4, 6.94503),
            (0.45, 9.40442),
            (0.5, 13.01026),
        ] {
            assert!(
                (z_hansen_goos(eta) - z).abs() < 2e-5,
                "η = {eta}: {} vs {z}",
                z_hansen_goos(eta)
            );
        }
    }

    #[test]
    fn enskog_rate_low_density_limit() {
        // As η → 0, g → 1 and Γ → 4√π σ² n √(kT/m).
        let eta = 1e-6;
        let n = 6.0 * eta / std::f64::consts::PI;
        let g = enskog_rate(eta, 1.0, 1.0) / (4.0 * std::f64::consts::PI.sqrt() * n);
        assert!((g - 1.0).abs() < 1e-5);
    }
}
