//! Range checks: each names its dotted field and the allowed range. The ranges are the
//! field list's ([`super::reference`]); the checks across fields are here.

use anyhow::{Context, Result, bail};

use super::reference::{Allowed, FIELDS, lookup};
use super::{Config, InitKind, SceneKind};

fn finite_in(name: &str, v: f64, lo: f64, hi: f64, lo_open: bool, hi_open: bool) -> Result<()> {
    let ok_lo = if lo_open { v > lo } else { v >= lo };
    let ok_hi = if hi_open { v < hi } else { v <= hi };
    if !v.is_finite() || !ok_lo || !ok_hi {
        let l = if lo_open { "(" } else { "[" };
        let h = if hi_open { ")" } else { "]" };
        bail!("config field `{name}` = {v} is outside the allowed range {l}{lo}, {hi}{h}");
    }
    Ok(())
}

/// Every range of the field list ([`FIELDS`]) on the config's own values.
fn check_ranges(c: &Config) -> Result<()> {
    let tree = toml::Value::try_from(c).context("the config does not serialise")?;
    for f in FIELDS {
        let value = lookup(&tree, f.name)
            .with_context(|| format!("config field `{}` is listed but missing", f.name))?;
        match (f.allowed, value) {
            (
                Allowed::Real {
                    lo,
                    hi,
                    lo_open,
                    hi_open,
                },
                toml::Value::Float(x),
            ) => finite_in(f.name, *x, lo, hi, lo_open, hi_open)?,
            (Allowed::Int { lo, hi }, toml::Value::Integer(x))
                if *x < 0 || (*x as u64) < lo || (*x as u64) > hi =>
            {
                bail!(
                    "config field `{}` = {x} is outside the allowed range {}",
                    f.name,
                    f.allowed.describe()
                );
            }
            (Allowed::Int { .. }, toml::Value::Integer(_)) => {}
            (Allowed::Vector { lo, hi }, toml::Value::Array(xs)) => {
                if xs.len() != 3 {
                    bail!(
                        "config field `{}` needs 3 numbers, not {}",
                        f.name,
                        xs.len()
                    );
                }
                for x in xs {
                    let v = x
                        .as_float()
                        .or_else(|| x.as_integer().map(|i| i as f64))
                        .with_context(|| {
                            format!("config field `{}` holds {x}, not a number", f.name)
                        })?;
                    finite_in(f.name, v, lo, hi, false, false)?;
                }
            }
            (Allowed::Vector { .. }, other) => {
                bail!("config field `{}` holds {other}, not 3 numbers", f.name)
            }
            (Allowed::Real { .. } | Allowed::Int { .. }, other) => {
                bail!("config field `{}` holds {other}, not a number", f.name)
            }
            _ => {}
        }
    }
    Ok(())
}

pub fn validate(c: &Config) -> Result<()> {
    check_ranges(c)?;
    if c.run.start_time != 0.0 && c.scene == SceneKind::Pan {
        bail!(
            "config field `run.start_time` is not for the pan: it starts at 0 after a pour, or \
             at its start file's Time (set it to 0)"
        );
    }
    let f = &c.forcing;
    if (f.beat_depth > 0.0 || f.beat_phase_rad > 0.0) && f.beat_hz == 0.0 {
        bail!(
            "config field `forcing.beat_hz` is 0 but `forcing.beat_depth` or \
             `forcing.beat_phase_rad` is not: a beat needs its frequency"
        );
    }
    if f.beat_hz > f.frequency_hz {
        bail!(
            "config field `forcing.beat_hz` = {} Hz is above `forcing.frequency_hz` = {} Hz: \
             a beat is slower than the motion it modulates",
            f.beat_hz,
            f.frequency_hz
        );
    }
    if c.pan.tilt_deg.abs() * (1.0 + f.beat_depth) >= 90.0 {
        bail!(
            "config field `forcing.beat_depth` = {} tilts the pan to 90° or more",
            f.beat_depth
        );
    }
    // Random close packing bounds a disordered start; FCC reaches π/√18 (the table's
    // upper end).
    if c.init.kind != InitKind::Fcc && c.box_.packing_fraction > 0.64 {
        bail!(
            "config field `box.packing_fraction` = {} is above 0.64 (random close packing): only `init.kind = \"fcc\"` goes higher",
            c.box_.packing_fraction
        );
    }
    if c.init.kind == InitKind::File && c.init.file.is_empty() {
        bail!(
            "config field `init.file` must name an extended XYZ file when `init.kind = \"file\"`"
        );
    }
    match c.scene {
        SceneKind::Plate | SceneKind::Ball if c.init.kind != InitKind::Pour => {
            bail!("config field `init.kind` must be \"pour\" for the plate and ball scenes")
        }
        SceneKind::Box if c.init.kind == InitKind::Pour => {
            bail!(
                "config field `init.kind` = \"pour\" is for the pan; the box takes fcc, random or file"
            )
        }
        SceneKind::Pan if matches!(c.init.kind, InitKind::Fcc | InitKind::Random) => {
            bail!("config field `init.kind` must be \"pour\" or \"file\" for the pan")
        }
        SceneKind::Pan if c.pan.lid_height > 0.0 => {
            let sigma = c.particles.diameter;
            if c.pan.lid_height < 2.0 * sigma {
                bail!(
                    "config field `pan.lid_height` = {} m is below two diameters ({} m)",
                    c.pan.lid_height,
                    2.0 * sigma
                );
            }
            // Random close packing bounds what can fit below a lid.
            let r = c.pan.radius_over_sigma * sigma;
            let capacity = 0.64 * (r - 0.5 * sigma).powi(2) * (c.pan.lid_height - sigma)
                / (sigma.powi(3) / 6.0);
            if (c.particles.n as f64) > capacity {
                bail!(
                    "config field `particles.n` = {} cannot fit below the lid (`pan.lid_height` = {} m holds at most {:.0})",
                    c.particles.n,
                    c.pan.lid_height,
                    capacity
                );
            }
        }
        _ => {}
    }
    Ok(())
}
