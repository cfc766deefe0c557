//! Extended XYZ (the format OVITO, ASE and LAMMPS tools read) with full-precision numbers.
//!
//! Header: `Lattice="Lx 0 0 0 Ly 0 0 0 Lz" Properties=species:S:1:pos:R:3:velo:R:3:
//! omega:R:3:radius:R:1:id:I:1 Time=t pbc="T T T"`. Numbers are written in Rust's
//! shortest round-trip form, so reading a file back gives the same bits.

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use glam::DVec3;

use crate::state::State;

/// A frame read from or written to a file.
#[derive(Clone, Debug, PartialEq)]
pub struct Frame {
    pub states: Vec<State>,
    pub radius: f64,
    pub time: f64,
    /// Orthorhombic cell edges, if the file has a `Lattice`.
    pub lattice: Option<DVec3>,
    pub pbc: [bool; 3],
}

/// What every frame of a run shares: the spheres' radius and the periodic cell (the box's
/// cube, the plate's periodic sides; none for the pan).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FrameCell {
    pub radius: f64,
    /// Orthorhombic cell edges from the origin, if the scene has a cell.
    pub lattice: Option<DVec3>,
    pub pbc: [bool; 3],
}

impl FrameCell {
    /// A container without a cell (the pan, the ball).
    pub fn open(radius: f64) -> FrameCell {
        FrameCell {
            radius,
            lattice: None,
            pbc: [false; 3],
        }
    }

    /// The extended XYZ frame of `states` at `time` in this cell.
    pub fn frame(&self, states: Vec<State>, time: f64) -> Frame {
        Frame {
            states,
            radius: self.radius,
            time,
            lattice: self.lattice,
            pbc: self.pbc,
        }
    }
}

/// Write a frame to any writer, line by line (large states never sit in memory twice).
pub fn write_to(w: &mut impl std::io::Write, f: &Frame) -> std::io::Result<()> {
    writeln!(w, "{}", f.states.len())?;
    if let Some(l) = f.lattice {
        write!(w, "Lattice=\"{:?} 0 0 0 {:?} 0 0 0 {:?}\" ", l.x, l.y, l.z)?;
    }
    let tf = |b: bool| if b { "T" } else { "F" };
    writeln!(
        w,
        "Properties=species:S:1:pos:R:3:velo:R:3:omega:R:3:radius:R:1:id:I:1 Time={:?} pbc=\"{} {} {}\"",
        f.time,
        tf(f.pbc[0]),
        tf(f.pbc[1]),
        tf(f.pbc[2])
    )?;
    for (i, st) in f.states.iter().enumerate() {
        let (p, v, o) = (st.pos, st.vel, st.spin);
        writeln!(
            w,
            "S {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {:?} {}",
            p.x, p.y, p.z, v.x, v.y, v.z, o.x, o.y, o.z, f.radius, i
        )?;
    }
    Ok(())
}

pub fn to_string(f: &Frame) -> String {
    let mut buf = Vec::with_capacity(f.states.len() * 200 + 256);
    write_to(&mut buf, f).expect("writing to memory");
    String::from_utf8(buf).expect("ASCII")
}

/// Write atomically: to a temporary file, then rename over the target.
pub fn write(path: &Path, f: &Frame) -> Result<()> {
    let tmp = path.with_extension("xyz.tmp");
    {
        let file =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        let mut w = std::io::BufWriter::new(file);
        write_to(&mut w, f)?;
        w.into_inner().map_err(|e| e.into_error())?.sync_all()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    Ok(())
}

/// Parse the value of `key=` in the comment line, quoted or bare.
fn header_value<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let lower = line.to_ascii_lowercase();
    let at = lower.find(&format!("{}=", key.to_ascii_lowercase()))?;
    let rest = &line[at + key.len() + 1..];
    if let Some(q) = rest.strip_prefix('"') {
        q.split('"').next()
    } else {
        rest.split_whitespace().next()
    }
}

/// Read the first frame of an extended XYZ file. Needs `pos`; reads `velo` (or `vel`,
/// `velocities`), `omega` and `radius` when present.
pub fn read(path: &Path) -> Result<Frame> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    parse(&text).with_context(|| format!("in {}", path.display()))
}

pub fn parse(text: &str) -> Result<Frame> {
    parse_next(&mut text.lines())
}

/// Every frame of an extended XYZ file, in order (a trajectory: one frame after another).
pub fn parse_frames(text: &str) -> Result<Vec<Frame>> {
    let mut lines = text.lines().peekable();
    let mut frames = Vec::new();
    while lines.peek().is_some_and(|l| !l.trim().is_empty()) {
        let f = parse_next(&mut lines).with_context(|| format!("frame {}", frames.len()))?;
        frames.push(f);
    }
    Ok(frames)
}

/// The frame that starts at the next line.
fn parse_next<'a>(lines: &mut impl Iterator<Item = &'a str>) -> Result<Frame> {
    let n: usize = lines
        .next()
        .ok_or_else(|| anyhow!("empty file"))?
        .trim()
        .parse()
        .context("first line must be the particle count")?;
    let header = lines
        .next()
        .ok_or_else(|| anyhow!("missing comment line"))?;
    let props = header_value(header, "Properties").unwrap_or("species:S:1:pos:R:3");
    // Column offsets of each property.
    let mut cols = std::collections::HashMap::new();
    let mut col = 0usize;
    let fields: Vec<&str> = props.split(':').collect();
    if !fields.len().is_multiple_of(3) {
        bail!("malformed Properties: {props}");
    }
    for chunk in fields.chunks(3) {
        let width: usize = chunk[2]
            .parse()
            .with_context(|| format!("bad width in Properties: {props}"))?;
        cols.insert(chunk[0].to_ascii_lowercase(), (col, width));
        col += width;
    }
    let pos_col = cols
        .get("pos")
        .ok_or_else(|| anyhow!("Properties has no pos"))?
        .0;
    let vel_col = ["velo", "vel", "velocities"]
        .iter()
        .find_map(|k| cols.get(*k))
        .map(|c| c.0);
    let spin_col = ["omega", "angular_velocity"]
        .iter()
        .find_map(|k| cols.get(*k))
        .map(|c| c.0);
    let radius_col = cols.get("radius").map(|c| c.0);
    let lattice = match header_value(header, "Lattice") {
        Some(l) => {
            let v: Vec<f64> = l
                .split_whitespace()
                .map(|x| x.parse())
                .collect::<Result<_, _>>()
                .context("bad Lattice")?;
            if v.len() != 9
                || v[1] != 0.0
                || v[2] != 0.0
                || v[3] != 0.0
                || v[5] != 0.0
                || v[6] != 0.0
                || v[7] != 0.0
            {
                bail!("only orthorhombic Lattice is supported: {l}");
            }
            Some(DVec3::new(v[0], v[4], v[8]))
        }
        None => None,
    };
    let time = header_value(header, "Time")
        .map(|t| t.parse())
        .transpose()
        .context("bad Time")?
        .unwrap_or(0.0);
    let pbc = match header_value(header, "pbc") {
        Some(p) => {
            let v: Vec<bool> = p
                .split_whitespace()
                .map(|x| x.eq_ignore_ascii_case("t"))
                .collect();
            [
                v.first() == Some(&true),
                v.get(1) == Some(&true),
                v.get(2) == Some(&true),
            ]
        }
        None => [lattice.is_some(); 3],
    };
    let mut states = Vec::with_capacity(n);
    let mut radius = f64::NAN;
    for k in 0..n {
        let line = lines
            .next()
            .ok_or_else(|| anyhow!("file ends after {k} of {n} particles"))?;
        let w: Vec<&str> = line.split_whitespace().collect();
        let num = |c: usize| -> Result<f64> {
            w.get(c)
                .ok_or_else(|| anyhow!("line {}: too few columns", k + 3))?
                .parse::<f64>()
                .with_context(|| format!("line {}: bad number", k + 3))
        };
        let v3 = |c: usize| -> Result<DVec3> { Ok(DVec3::new(num(c)?, num(c + 1)?, num(c + 2)?)) };
        let pos = v3(pos_col)?;
        let vel = vel_col.map(v3).transpose()?.unwrap_or(DVec3::ZERO);
        let spin = spin_col.map(v3).transpose()?.unwrap_or(DVec3::ZERO);
        if let Some(c) = radius_col {
            radius = num(c)?;
        }
        if !(pos.is_finite() && vel.is_finite() && spin.is_finite()) {
            bail!("line {}: non-finite value", k + 3);
        }
        states.push(State { pos, vel, spin });
    }
    Ok(Frame {
        states,
        radius,
        time,
        lattice,
        pbc,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_keeps_every_bit() {
        let states = vec![
            State {
                pos: DVec3::new(0.1, 1.0 / 3.0, 2.0),
                vel: DVec3::new(-1e-300, 5.0, 1e10),
                spin: DVec3::new(1.0, 2.0, 3.0),
            },
            State {
                pos: DVec3::new(std::f64::consts::PI, 0.0, -0.0),
                vel: DVec3::ONE,
                spin: DVec3::ZERO,
            },
        ];
        let f = Frame {
            states,
            radius: 0.5,
            time: 12.25,
            lattice: Some(DVec3::splat(7.5)),
            pbc: [true; 3],
        };
        let g = parse(&to_string(&f)).unwrap();
        assert_eq!(f, g);
    }

    #[test]
    fn a_trajectory_reads_back_frame_by_frame() {
        let frame = |t: f64| Frame {
            states: vec![State {
                pos: DVec3::new(t, 1.0 / 3.0, 0.0),
                vel: DVec3::ONE,
                spin: DVec3::ZERO,
            }],
            radius: 0.5,
            time: t,
            lattice: None,
            pbc: [false; 3],
        };
        let text: String = [0.0, 0.25, 0.5].map(|t| to_string(&frame(t))).concat();
        let frames = parse_frames(&text).unwrap();
        assert_eq!(frames, [0.0, 0.25, 0.5].map(frame));
        // A frame cut short is named.
        let cut = &text[..text.len() - 10];
        let e = format!("{:#}", parse_frames(cut).unwrap_err());
        assert!(e.contains("frame 2"), "{e}");
    }

    #[test]
    fn reads_a_plain_foreign_file() {
        let g =
            parse("2\nProperties=species:S:1:pos:R:3 pbc=\"F F F\"\nAr 0 0 0\nAr 1 2 3\n").unwrap();
        assert_eq!(g.states[1].pos, DVec3::new(1.0, 2.0, 3.0));
        assert_eq!(g.lattice, None);
    }
}
