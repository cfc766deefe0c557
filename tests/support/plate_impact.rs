//! Independent reference for the first impact of a ball released at rest onto a
//! sinusoidal plate: a fine scan of the gap, then bisection to the last bit. It shares
//! no code with the engine's derivative-bound search. Included by `tests/ball.rs` and
//! `examples/root_tolerance.rs` (`#[path]`).

/// First time at which `height − g t²/2 − radius − A sin(ωt + φ)` reaches zero.
pub fn first_plate_impact(
    height: f64,
    radius: f64,
    g: f64,
    amplitude: f64,
    omega: f64,
    phase: f64,
) -> f64 {
    let gap = |t: f64| height - 0.5 * g * t * t - radius - amplitude * (omega * t + phase).sin();
    let (mut t, dt) = (0.0, 1e-6);
    while gap(t + dt) > 0.0 {
        t += dt;
    }
    let (mut lo, mut hi) = (t, t + dt);
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if gap(mid) > 0.0 { lo = mid } else { hi = mid }
    }
    0.5 * (lo + hi)
}
