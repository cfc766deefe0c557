//! Circulation measures of the pan (Eqs. 9, 10), bed height, kinetic energy.

use glam::DVec3;

use crate::engine::State;
use crate::predict::motion::WallMotion;
use crate::scene::pan::Pan;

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
        let that = DVec3::Z.cross(rhat);
        wt += v.dot(that) / d;
        let a = r - (h0 * DVec3::Z + r0 * rhat);
        let alen = a.length();
        if alen > 0.0 {
            wr += v.dot(that.cross(a / alen)) / alen;
        }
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
}
