//! Trajectories: frames of every sphere at regular simulated times, as one extended XYZ
//! file (OVITO, ASE), one VTK PolyData file per frame with a `.pvd` index (ParaView), or
//! LAMMPS `dump custom` text. A run resumed from a checkpoint cuts the trajectory back to
//! the frames the checkpoint had seen, so no frame is lost or doubled.

use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::{Deserialize, Serialize};

use super::append::Appender;
use super::xyz::FrameCell;
use super::{lammps, vtk, xyz};
use crate::state::State;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Format {
    /// `trajectory.xyz`, all frames in one extended XYZ file.
    Xyz,
    /// `trajectory/frame_NNNNNN.vtp` and `trajectory.pvd`.
    Vtk,
    /// `trajectory.lammpstrj`.
    Lammps,
}

/// How far a trajectory had got: what a checkpoint keeps of it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Mark {
    /// Frame times so far.
    pub times: Vec<f64>,
    /// Length of the single file (xyz, lammps) after the last frame.
    pub bytes: u64,
}

pub struct Trajectory {
    format: Format,
    dir: PathBuf,
    cell: FrameCell,
    mark: Mark,
    /// The open single file (xyz, lammps).
    file: Option<Appender>,
}

impl Trajectory {
    /// A trajectory in `dir` that continues from `mark` (a fresh one from the default),
    /// cutting off anything written after it.
    pub fn open(dir: &Path, format: Format, cell: FrameCell, mark: Mark) -> Result<Trajectory> {
        let file = match format {
            Format::Vtk => {
                std::fs::create_dir_all(dir.join("trajectory"))?;
                None
            }
            Format::Xyz | Format::Lammps => {
                Some(Appender::open(&dir.join(file_name(format)), mark.bytes)?)
            }
        };
        Ok(Trajectory {
            format,
            dir: dir.to_path_buf(),
            cell,
            mark,
            file,
        })
    }

    /// Append the frame of `states` at time `t`.
    pub fn write(&mut self, states: &[State], t: f64) -> Result<()> {
        if let Some(&last) = self.mark.times.last() {
            // A frame clock that stands still would fill the disk with one frame.
            anyhow::ensure!(
                t > last,
                "trajectory frame at t = {t} does not follow the last one at {last}"
            );
        }
        let k = self.mark.times.len();
        let text = match self.format {
            Format::Xyz => xyz::to_string(&self.cell.frame(states.to_vec(), t)),
            Format::Lammps => lammps::frame(states, &self.cell, t, k as u64),
            Format::Vtk => {
                let name = frame_name(k);
                vtk::write(
                    &self.dir.join(&name),
                    &vtk::polydata(states, self.cell.radius, t),
                )?;
                self.mark.times.push(t);
                // The index grows with every frame; past 1000 frames it is rewritten
                // every 100th and at the end.
                if self.mark.times.len() <= 1000 || self.mark.times.len().is_multiple_of(100) {
                    self.write_index()?;
                }
                return Ok(());
            }
        };
        self.file
            .as_mut()
            .expect("a single-file format")
            .write(&text)?;
        self.mark.times.push(t);
        Ok(())
    }

    fn write_index(&self) -> Result<()> {
        let frames: Vec<(f64, String)> = self
            .mark
            .times
            .iter()
            .enumerate()
            .map(|(k, &t)| (t, frame_name(k)))
            .collect();
        vtk::write(
            &self.dir.join(file_name(Format::Vtk)),
            &vtk::collection(&frames),
        )
    }

    /// Everything written so far on disk; the mark a checkpoint keeps.
    pub fn flush(&mut self) -> Result<Mark> {
        match self.file.as_mut() {
            Some(f) => self.mark.bytes = f.flush()?,
            None => self.write_index()?,
        }
        Ok(self.mark.clone())
    }

    pub fn frames(&self) -> usize {
        self.mark.times.len()
    }
}

/// The trajectory's one file: all frames (xyz, lammps), or the index of the frames (vtk).
fn file_name(format: Format) -> &'static str {
    match format {
        Format::Xyz => "trajectory.xyz",
        Format::Lammps => "trajectory.lammpstrj",
        Format::Vtk => "trajectory.pvd",
    }
}

fn frame_name(k: usize) -> String {
    format!("trajectory/frame_{k:06}.vtp")
}
