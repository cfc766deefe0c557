//! Angles of the observers (the zone of contact, the fits' phases) compared on the circle.

/// Difference of two phases in degrees, folded into (−180, 180].
pub fn phase_difference(a_deg: f64, b_deg: f64) -> f64 {
    let d = (a_deg - b_deg).rem_euclid(360.0);
    if d > 180.0 { d - 360.0 } else { d }
}
