//! Circulation measures of the pan (Eqs. 9, 10), bed height, kinetic energy.

use glam::DVec3;

use crate::predict::motion::WallMotion;
use crate::scene::pan::Pan;
use crate::state::State;

/// One sample of the bed.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FlowSample {
    /// Eq. 9: mean angular velocity about the lab z axis (rad/s; > 0 counter-clockwise).
    pub omega_t: f64,
    /// Eq. 10: mean angular velocity about the circle r₀ = 0.75R at height h₀ = 0.75H
    /// (rad/s; > 0 when the top surface flows outward).
    pub omega_r: f64,
    /// Centre height above the bottom plane: mean and 95th percentile (m).
    pub height_mean: f64,
    pub height_p95: f64,
    /// Kinetic energy, translational + rotational (J).
    pub kinetic: f64,
}

/// Eq. 9 and Eq. 10 for the states at time `t`.
pub fn sample(pan: &Pan, states: &[State], t: f64) -> FlowSample {
    let (r0, h0) = (0.75 * pan.radius, 0.75 * pan.depth);
    let (n, _) = pan.motion.normal(t);
    let (c, _) = pan.motion.point(t);
    let inertia = 0.1 * pan.mass * pan.sigma * pan.sigma;
    let (mut wt, mut wr, mut ke, mut counted) = (0.0, 0.0, 0.0, 0usize);
    let mut heights: Vec<f64> = Vec::with_capacity(states.len());
    for s in states {
        let (r, v) = (s.pos, s.vel);
        ke += 0.5 * pan.mass * v.length_squared() + 0.5 * inertia * s.spin.length_squared();
        heights.push(n.dot(r - c));
        let d = r.truncate().length();
        if d == 0.0 {
            continue;
        }
        let rhat = DVec3::new(r.x / d, r.y / d, 0.0);
        wt += v.dot(DVec3::Z.cross(rhat)) / d;
        wr += poloidal_rate(r, v, r0, h0, 0.0);
        counted += 1;
    }
    let k = counted.max(1) as f64;
    heights.sort_by(f64::total_cmp);
    let mean = heights.iter().sum::<f64>() / heights.len().max(1) as f64;
    let p95 = heights
        .get(((heights.len() as f64 * 0.95) as usize).min(heights.len().saturating_sub(1)))
        .copied();
    FlowSample {
        omega_t: wt / k,
        omega_r: wr / k,
        height_mean: mean,
        height_p95: p95.unwrap_or(0.0),
        kinetic: ke,
    }
}

/// One sphere's term of Eq. 10: its angular velocity `v · (t̂ × â) / |a|` about the
/// circle of radius `r0` at height `h0` (`a` from the circle's nearest point in the
/// sphere's vertical plane through the axis), 0 on the axis, on the circle, or closer to
/// it than `a_min`.
fn poloidal_rate(r: DVec3, v: DVec3, r0: f64, h0: f64, a_min: f64) -> f64 {
    let d = r.truncate().length();
    if d == 0.0 {
        return 0.0;
    }
    let rhat = DVec3::new(r.x / d, r.y / d, 0.0);
    let a = r - (h0 * DVec3::Z + r0 * rhat);
    let alen = a.length();
    if alen > 0.0 && alen >= a_min {
        v.dot(DVec3::Z.cross(rhat).cross(a / alen)) / alen
    } else {
        0.0
    }
}

/// The distance |a| of `r` from the circle of radius `r0` at height `h0` about the axis.
fn distance_from_circle(r: DVec3, r0: f64, h0: f64) -> f64 {
    let d = r.truncate().length();
    let rhat = DVec3::new(r.x / d, r.y / d, 0.0);
    (r - (h0 * DVec3::Z + r0 * rhat)).length()
}

/// The names of [`diagnostics`]' values, in order.
pub const DIAGNOSTICS: [&str; 18] = [
    "omega_r_r0_0.50R_h0_0.75H",
    "omega_r_r0_0.90R_h0_0.75H",
    "omega_r_r0_0.75R_h0_0.50H",
    "omega_r_r0_0.75R_h0_1.00H",
    "omega_r_h0_0.75_measured_H",
    "omega_r_pan_frame",
    "omega_r_without_a_below_1sigma",
    "omega_r_without_a_below_2sigma",
    "omega_r_from_a_below_1sigma",
    "omega_r_weight_median_a_over_sigma",
    "omega_t_pan_frame",
    "fraction_above_2H",
    "fraction_above_4H",
    "vertical_temperature",
    "decay_length_over_sigma",
    "measured_bed_height_over_sigma",
    "upper_half_x_over_sigma",
    "upper_half_y_over_sigma",
];

/// Diagnostics of one sample (opt-in, `run.diagnostics`): ω_r's sensitivity to its
/// circle (r₀, h₀), to the measured bed height instead of H from Φ, to the frame (the
/// pan's centre and velocity instead of the lab's axis), and to the spheres nearest the
/// circle, whose 1/a weight is largest (the part of the sum from a < σ, and the median
/// a of the weight); ω_t in the pan frame; and gas criteria: the fractions of spheres
/// more than 2H and 4H above the bottom, the vertical granular temperature (m²/s²), the
/// decay length of the density above the median height (the mean excess height over
/// it: for an exponential atmosphere, its scale height) and the measured bed height
/// (twice the mean centre height above the bottom); and the heap's orientation: the
/// horizontal centre of the upper half of the spheres (above the median height) from the
/// pan's centre, in σ. A heap leaning one way has it off-centre towards its thick side; a
/// rigid heap that drifts turns it, a steady flow in a still heap does not. In the order
/// of [`DIAGNOSTICS`].
pub fn diagnostics(pan: &Pan, states: &[State], t: f64) -> [f64; 18] {
    let (n, _) = pan.motion.normal(t);
    let (c, vc) = pan.motion.point(t);
    let sigma = pan.sigma;
    let heights: Vec<f64> = states.iter().map(|s| n.dot(s.pos - c)).collect();
    let h_mean = heights.iter().sum::<f64>() / heights.len().max(1) as f64;
    let measured = 2.0 * h_mean;
    // ω_r about the circle (r0, h0), over the spheres with a ≥ a_min, in a frame moving
    // with `origin` and `drift`.
    let roll = |r0: f64, h0: f64, a_min: f64, origin: DVec3, drift: DVec3| -> (f64, f64) {
        let (mut sum, mut near, mut count) = (0.0, 0.0, 0usize);
        for s in states {
            let r = s.pos - DVec3::new(origin.x, origin.y, 0.0);
            if r.truncate().length() == 0.0 {
                continue;
            }
            let w = poloidal_rate(r, s.vel - DVec3::new(drift.x, drift.y, 0.0), r0, h0, a_min);
            sum += w;
            if distance_from_circle(r, r0, h0) < sigma {
                near += w;
            }
            count += 1;
        }
        let k = count.max(1) as f64;
        (sum / k, near / k)
    };
    let (r, h) = (pan.radius, pan.depth);
    let lab = (DVec3::ZERO, DVec3::ZERO);
    let base = roll(0.75 * r, 0.75 * h, 0.0, lab.0, lab.1);
    // Where the weight of ω_r sits: the median distance a from the circle, weighted by 1/a.
    let mut weights: Vec<(f64, f64)> = states
        .iter()
        .filter(|s| s.pos.truncate().length() > 0.0)
        .map(|s| {
            let a = distance_from_circle(s.pos, 0.75 * r, 0.75 * h);
            (a, 1.0 / a.max(1e-12))
        })
        .collect();
    weights.sort_by(|x, y| x.0.total_cmp(&y.0));
    let total: f64 = weights.iter().map(|w| w.1).sum();
    let mut acc = 0.0;
    let median_a = weights
        .iter()
        .find(|w| {
            acc += w.1;
            acc >= 0.5 * total
        })
        .map_or(f64::NAN, |w| w.0);
    // ω_t about the pan's centre, relative to its velocity.
    let (mut wt, mut counted) = (0.0, 0usize);
    for st in states {
        let rr = (st.pos - c).truncate();
        let d = rr.length();
        if d > 0.0 {
            let v = (st.vel - vc).truncate();
            wt += (rr.x * v.y - rr.y * v.x) / (d * d);
            counted += 1;
        }
    }
    let above = |k: f64| {
        heights.iter().filter(|&&z| z > k * h).count() as f64 / heights.len().max(1) as f64
    };
    let vz_mean = states.iter().map(|s| s.vel.z).sum::<f64>() / states.len().max(1) as f64;
    let tz = states
        .iter()
        .map(|s| (s.vel.z - vz_mean).powi(2))
        .sum::<f64>()
        / states.len().max(1) as f64;
    let mut sorted = heights.clone();
    sorted.sort_by(f64::total_cmp);
    let median = sorted.get(sorted.len() / 2).copied().unwrap_or(0.0);
    let excess: Vec<f64> = sorted
        .iter()
        .filter(|&&z| z > median)
        .map(|z| z - median)
        .collect();
    let decay = excess.iter().sum::<f64>() / excess.len().max(1) as f64;
    let (mut upper, mut uppers) = (DVec3::ZERO, 0usize);
    for (st, &z) in states.iter().zip(&heights) {
        if z > median {
            upper += st.pos - c;
            uppers += 1;
        }
    }
    let upper = upper / (uppers.max(1) as f64 * sigma);
    [
        roll(0.5 * r, 0.75 * h, 0.0, lab.0, lab.1).0,
        roll(0.9 * r, 0.75 * h, 0.0, lab.0, lab.1).0,
        roll(0.75 * r, 0.5 * h, 0.0, lab.0, lab.1).0,
        roll(0.75 * r, 1.0 * h, 0.0, lab.0, lab.1).0,
        roll(0.75 * r, 0.75 * measured, 0.0, lab.0, lab.1).0,
        roll(0.75 * r, 0.75 * h, 0.0, c, vc).0,
        roll(0.75 * r, 0.75 * h, sigma, lab.0, lab.1).0,
        roll(0.75 * r, 0.75 * h, 2.0 * sigma, lab.0, lab.1).0,
        // The part of ω_r from the spheres within σ of the circle: a sum, so that block
        // means are means (a per-sample share would blow up where ω_r crosses zero).
        base.1,
        median_a / sigma,
        wt / counted.max(1) as f64,
        above(2.0),
        above(4.0),
        tz,
        decay / sigma,
        measured / sigma,
        upper.x,
        upper.y,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn pan() -> Pan {
        Pan::from_config(&Config::default())
    }

    #[test]
    fn rigid_rotation_gives_its_angular_velocity_and_no_radial_flow() {
        let p = pan();
        let w = -2.0;
        let states: Vec<State> = (0..50)
            .map(|k| {
                let (r, th) = (0.01 + 0.002 * k as f64, 0.3 * k as f64);
                let pos = DVec3::new(r * th.cos(), r * th.sin(), 0.02);
                State {
                    pos,
                    vel: w * DVec3::Z.cross(pos),
                    spin: DVec3::ZERO,
                }
            })
            .collect();
        let s = sample(&p, &states, 0.0);
        assert!((s.omega_t - w).abs() < 1e-12);
        // Rigid rotation has no velocity in the vertical planes through the axis.
        assert!(s.omega_r.abs() < 1e-12);
    }

    #[test]
    fn outward_flow_on_top_is_positive() {
        let p = pan();
        let (r0, h0) = (0.75 * p.radius, 0.75 * p.depth);
        // One particle above the circulation centre moving outward, one below moving inward.
        let top = State {
            pos: DVec3::new(r0, 0.0, h0 + 0.01),
            vel: DVec3::new(0.1, 0.0, 0.0),
            spin: DVec3::ZERO,
        };
        let bottom = State {
            pos: DVec3::new(r0, 0.0, h0 - 0.01),
            vel: DVec3::new(-0.1, 0.0, 0.0),
            spin: DVec3::ZERO,
        };
        let s = sample(&p, &[top, bottom], 0.0);
        assert!((s.omega_r - 10.0).abs() < 1e-9, "{}", s.omega_r);
    }

    #[test]
    fn a_rigid_roll_about_the_circle_reads_the_same_in_every_variant_that_keeps_it() {
        let p = pan();
        let (r0, h0, sigma) = (0.75 * p.radius, 0.75 * p.depth, p.sigma);
        let omega = 3.0;
        // Half the spheres 0.5σ from the circle, half 3σ, all rolling at ω about it.
        let states: Vec<State> = (0..200)
            .map(|k| {
                let (th, phi) = (0.1 * k as f64, 0.7 * k as f64);
                let a = if k % 2 == 0 { 0.5 * sigma } else { 3.0 * sigma };
                let rhat = DVec3::new(th.cos(), th.sin(), 0.0);
                let ahat = phi.cos() * rhat + phi.sin() * DVec3::Z;
                State {
                    pos: r0 * rhat + h0 * DVec3::Z + a * ahat,
                    vel: omega * a * DVec3::Z.cross(rhat).cross(ahat),
                    spin: DVec3::ZERO,
                }
            })
            .collect();
        let d = diagnostics(&p, &states, 0.0);
        let at = |name: &str| d[DIAGNOSTICS.iter().position(|n| *n == name).unwrap()];
        assert!((sample(&p, &states, 0.0).omega_r - omega).abs() < 1e-12);
        // Only the spheres 3σ away are left without those nearer than 1σ (or 2σ).
        assert!((at("omega_r_without_a_below_1sigma") - 0.5 * omega).abs() < 1e-12);
        assert!((at("omega_r_without_a_below_2sigma") - 0.5 * omega).abs() < 1e-12);
        assert!((at("omega_r_from_a_below_1sigma") - 0.5 * omega).abs() < 1e-12);
        // The 1/a weight: 2/σ per near sphere against 1/(3σ), so the median is a near one.
        assert!((at("omega_r_weight_median_a_over_sigma") - 0.5).abs() < 1e-9);
        // Another circle does not see the same roll.
        assert!((at("omega_r_r0_0.50R_h0_0.75H") - omega).abs() > 0.1);
        // Heights along the bottom's normal: the measured bed height and the fractions.
        let (n, _) = p.motion.normal(0.0);
        let (c, _) = p.motion.point(0.0);
        let hs: Vec<f64> = states.iter().map(|s| n.dot(s.pos - c)).collect();
        let mean = hs.iter().sum::<f64>() / hs.len() as f64;
        assert!((at("measured_bed_height_over_sigma") - 2.0 * mean / sigma).abs() < 1e-9);
        let above = hs.iter().filter(|&&z| z > 2.0 * p.depth).count() as f64 / 200.0;
        assert_eq!(at("fraction_above_2H"), above);
        // The upper half of this ring (sin φ > 0 sits higher) is centred on the axis.
        assert!(at("upper_half_x_over_sigma").abs() < 2.0);
        // A heap: the spheres at x > 0 lifted by 10σ, its upper half; centred at 2r₀/π.
        let heap: Vec<State> = states
            .iter()
            .map(|s| State {
                pos: s.pos
                    + if s.pos.x > 0.0 {
                        10.0 * sigma * DVec3::Z
                    } else {
                        DVec3::ZERO
                    },
                ..*s
            })
            .collect();
        let h = diagnostics(&p, &heap, 0.0);
        let ux = h[DIAGNOSTICS
            .iter()
            .position(|n| *n == "upper_half_x_over_sigma")
            .unwrap()];
        assert!(ux > 0.5 * r0 / sigma, "{ux}");
    }
}
