//! Normal coefficient of restitution as a function of the impact speed.

/// A restitution law `e(v)`; `v ≥ 0` is the normal (or, for the pan bottom, the full)
/// impact speed.
pub trait NormalRestitution: Copy + Send + Sync {
    fn e(&self, v: f64) -> f64;
}

/// Constant `e`; `e = 1` is elastic.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Constant(pub f64);

impl NormalRestitution for Constant {
    #[inline(always)]
    fn e(&self, _v: f64) -> f64 {
        self.0
    }
}

/// The paper's Eq. 7: `e = 1 − B v^{3/4}` below `v₀ = √(gσ)`, `ε` above, with
/// `B = (1 − ε) v₀^{−3/4}` so that `e` is continuous at `v₀`. Slow impacts are nearly
/// elastic but still lose `B v^{3/4}`, so a bed at rest would still collapse (impact times
/// shrinking like k^{−4/3} sum to a finite time); the engine's TC model
/// (`EngineParams::contact_duration`) and the floors' TC speed (`collide::bottom`) remove that.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VelocityDependent {
    pub epsilon: f64,
    pub v0: f64,
    b: f64,
}

impl VelocityDependent {
    pub fn new(epsilon: f64, g: f64, sigma: f64) -> Self {
        let v0 = (g * sigma).sqrt();
        Self {
            epsilon,
            v0,
            b: (1.0 - epsilon) * v0.powf(-0.75),
        }
    }
}

impl NormalRestitution for VelocityDependent {
    #[inline]
    fn e(&self, v: f64) -> f64 {
        if v < self.v0 {
            // v^{3/4} = √(v √v): two correctly rounded square roots and a product, within
            // about one ulp, at a fraction of `powf`'s cost (a sixth of the pair operator).
            let root = v.sqrt();
            1.0 - self.b * (v * root).sqrt()
        } else {
            self.epsilon
        }
    }
}

/// Either law, chosen by the config; used where the choice is not on the hot path.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RestitutionLaw {
    Constant(Constant),
    Velocity(VelocityDependent),
}

impl NormalRestitution for RestitutionLaw {
    #[inline]
    fn e(&self, v: f64) -> f64 {
        match self {
            RestitutionLaw::Constant(c) => c.e(v),
            RestitutionLaw::Velocity(l) => l.e(v),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eq7_is_continuous_and_limits_to_elastic() {
        let law = VelocityDependent::new(0.6, 9.81, 0.0115);
        assert_eq!(law.e(0.0), 1.0);
        let below = law.e(law.v0 * (1.0 - 1e-12));
        assert!((below - 0.6).abs() < 1e-11);
        assert_eq!(law.e(2.0 * law.v0), 0.6);
        assert!(law.e(0.5 * law.v0) > 0.6 && law.e(0.5 * law.v0) < 1.0);
        for v in [1e-9f64, 1e-3, 0.05, 0.2, 0.33] {
            let exact = 1.0 - law.b * v.powf(0.75);
            assert!((law.e(v) - exact).abs() <= 2e-16, "{v}");
        }
    }
}
