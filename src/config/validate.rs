//! Range checks: each names its dotted field and the allowed range.

use anyhow::{Result, bail};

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

pub fn validate(c: &Config) -> Result<()> {
    finite_in(
        "run.equilibrate",
        c.run.equilibrate,
        0.0,
        1e12,
        false,
        false,
    )?;
    finite_in("run.duration", c.run.duration, 0.0, 1e12, false, false)?;
    finite_in(
        "run.sample_every",
        c.run.sample_every,
        0.0,
        1e12,
        true,
        false,
    )?;
    finite_in(
        "run.checkpoint_every",
        c.run.checkpoint_every,
        0.0,
        1e12,
        false,
        false,
    )?;
    if c.run.checkpoint_every > 0.0 && c.scene != SceneKind::Pan {
        bail!(
            "config field `run.checkpoint_every` is supported by the pan scene only (set it to 0)"
        );
    }
    if c.run.blocks < 2 {
        bail!(
            "config field `run.blocks` = {} must be at least 2",
            c.run.blocks
        );
    }
    if c.particles.n < 1 || c.particles.n > 100_000_000 {
        bail!(
            "config field `particles.n` = {} is outside the allowed range [1, 1e8]",
            c.particles.n
        );
    }
    // Random close packing bounds a disordered start; FCC reaches π/√18.
    let eta_max = if c.init.kind == InitKind::Fcc {
        std::f64::consts::PI / 18f64.sqrt()
    } else {
        0.64
    };
    finite_in(
        "box.packing_fraction",
        c.box_.packing_fraction,
        0.0,
        eta_max,
        true,
        false,
    )?;
    finite_in(
        "collisions.restitution",
        c.collisions.restitution,
        0.0,
        1.0,
        false,
        false,
    )?;
    finite_in("collisions.mu", c.collisions.mu, 0.0, 1e6, false, false)?;
    finite_in(
        "collisions.beta0",
        c.collisions.beta0,
        -1.0,
        1.0,
        false,
        false,
    )?;
    finite_in("engine.shell", c.engine.shell, 0.0, 10.0, true, false)?;
    finite_in(
        "engine.bucket_width",
        c.engine.bucket_width,
        0.0,
        1e12,
        false,
        false,
    )?;
    finite_in(
        "engine.events_per_bucket",
        c.engine.events_per_bucket,
        0.0,
        1e6,
        true,
        false,
    )?;
    if c.engine.n_buckets > 1 << 28 {
        bail!(
            "config field `engine.n_buckets` = {} is above 2^28",
            c.engine.n_buckets
        );
    }
    finite_in(
        "init.compress_rate",
        c.init.compress_rate,
        0.0,
        10.0,
        true,
        false,
    )?;
    if c.init.kind == InitKind::File && c.init.file.is_empty() {
        bail!(
            "config field `init.file` must name an extended XYZ file when `init.kind = \"file\"`"
        );
    }
    finite_in(
        "collisions.tc_time",
        c.collisions.tc_time,
        0.0,
        1.0,
        false,
        false,
    )?;
    finite_in(
        "collisions.wall_tc_time",
        c.collisions.wall_tc_time,
        0.0,
        1.0,
        false,
        false,
    )?;
    finite_in(
        "init.settle_time",
        c.init.settle_time,
        0.0,
        1e6,
        false,
        false,
    )?;
    finite_in(
        "engine.root_tolerance",
        c.engine.root_tolerance,
        1e-15,
        1e-3,
        false,
        false,
    )?;
    finite_in(
        "particles.diameter",
        c.particles.diameter,
        0.0,
        1e3,
        true,
        false,
    )?;
    finite_in("particles.mass", c.particles.mass, 0.0, 1e6, true, false)?;
    finite_in(
        "collisions.epsilon",
        c.collisions.epsilon,
        0.0,
        1.0,
        false,
        false,
    )?;
    finite_in(
        "collisions.bottom_epsilon",
        c.collisions.bottom_epsilon,
        0.0,
        1.0,
        false,
        false,
    )?;
    finite_in(
        "collisions.wall_restitution",
        c.collisions.wall_restitution,
        0.0,
        1.0,
        false,
        false,
    )?;
    finite_in(
        "pan.radius_over_sigma",
        c.pan.radius_over_sigma,
        1.0,
        1e4,
        false,
        false,
    )?;
    finite_in("pan.tilt_deg", c.pan.tilt_deg, 0.0, 45.0, false, true)?;
    finite_in(
        "pan.orbit_over_sigma",
        c.pan.orbit_over_sigma,
        0.0,
        1e3,
        false,
        false,
    )?;
    finite_in("pan.lid_height", c.pan.lid_height, 0.0, 1e3, false, false)?;
    finite_in(
        "pan.volume_fraction",
        c.pan.volume_fraction,
        0.0,
        0.74,
        true,
        false,
    )?;
    finite_in(
        "forcing.frequency_hz",
        c.forcing.frequency_hz,
        0.0,
        1e5,
        false,
        false,
    )?;
    finite_in(
        "forcing.alpha_deg",
        c.forcing.alpha_deg,
        -360.0,
        720.0,
        false,
        false,
    )?;
    finite_in("forcing.gravity", c.forcing.gravity, 0.0, 1e4, true, false)?;
    finite_in("plate.amplitude", c.plate.amplitude, 0.0, 1e3, false, false)?;
    finite_in(
        "plate.length_over_sigma",
        c.plate.length_over_sigma,
        3.0,
        1e5,
        false,
        false,
    )?;
    finite_in(
        "plate.ball_height",
        c.plate.ball_height,
        -1e3,
        1e3,
        false,
        false,
    )?;
    match c.scene {
        SceneKind::Plate | SceneKind::Ball if c.init.kind != InitKind::Pour => {
            bail!("config field `init.kind` must be \"pour\" for the plate and ball scenes")
        }
        SceneKind::Ball if c.plate.ball_height < c.plate.amplitude + 0.5 * c.particles.diameter => {
            bail!(
                "config field `plate.ball_height` = {} m puts the ball into the plate (it must exceed amplitude + σ/2)",
                c.plate.ball_height
            )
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
