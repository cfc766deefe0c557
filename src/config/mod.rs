//! Run configuration: TOML files, `--set key=value` overrides, validation.
//!
//! Every field has a default (the paper's value where the paper has one). Unknown keys,
//! wrong types and impossible values are refused before any work, naming the dotted field.

pub mod reference;
mod validate;

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};

pub use validate::validate;

/// The paper's toroidal state point (f = 25.5 Hz, α = 144°), compiled into the binary:
/// what `panflow run` runs without a config.
pub const DEFAULT_CONFIG: &str = include_str!("../../configs/paper.toml");

/// `engine.kind`: the lazy engine, or the reference engine that advances every particle
/// at every event (the check of the lazy one). `run::params` translates it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum EngineKind {
    Lazy,
    Reference,
}

/// `output.trajectory_format`: the trajectory's file format. `run::params` translates it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrajectoryFormat {
    /// `trajectory.xyz`, all frames in one extended XYZ file.
    Xyz,
    /// `trajectory/frame_NNNNNN.vtp` and `trajectory.pvd`.
    Vtk,
    /// `trajectory.lammpstrj`.
    Lammps,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SceneKind {
    /// Periodic cube of hard spheres, reduced units σ = m = kT = 1.
    Box,
    /// The vibrated, tilted, precessing pan of Baran et al. (2007), SI units.
    Pan,
    /// A flat floor vibrated vertically, periodic sides (the pan's kernels in isolation).
    Plate,
    /// One sphere on a vibrated plate.
    Ball,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FloorLaw {
    /// Eq. 7 at |u| with `collisions.bottom_epsilon` (the paper's bottom).
    Eq7,
    /// Constant restitution `collisions.restitution`.
    Constant,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BottomLaw {
    /// The paper's one-parameter law: `v_rel' = e(|u|)[u − 2(u·n)n]`, spin unchanged.
    Paper,
    /// Walton's operator against the moving bottom: e(v_n) of Eq. 7 with
    /// `collisions.bottom_epsilon`, Coulomb friction `collisions.mu`, `collisions.beta0`.
    Walton,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CollisionModel {
    /// No tangential force, no spin.
    Smooth,
    /// Constant tangential restitution `β = collisions.beta0`, no friction limit.
    Rough,
    /// Walton: `β = min(β₀, −1 + 3.5 μ (1+e) v_n/v_t)`.
    Walton,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Invariants {
    /// Always on: overlap depth at every collision, escapes every 100 samples, the clock
    /// never running backwards, the final state finite.
    Cheap,
    /// Also, at every sample of the pan (every 100 in equilibration): every state finite,
    /// a full overlap scan, every particle inside, the calendar against the particles.
    Full,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum InitKind {
    /// Pan: spheres placed on a lattice above the bottom, released, settled in the pan at rest.
    Pour,
    Fcc,
    Random,
    File,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    pub scene: SceneKind,
    pub run: RunConfig,
    pub particles: ParticlesConfig,
    #[serde(rename = "box")]
    pub box_: BoxConfig,
    pub pan: PanConfig,
    pub plate: PlateConfig,
    pub ball: BallConfig,
    pub forcing: ForcingConfig,
    pub collisions: CollisionConfig,
    pub engine: EngineConfig,
    pub init: InitConfig,
    pub output: OutputConfig,
    pub sweep: SweepConfig,
}

/// How a sweep runs its points (`panflow sweep`); a single run ignores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SweepConfig {
    /// Independent runs (replicas) per state point.
    pub replicas: u32,
}

impl Default for SweepConfig {
    fn default() -> Self {
        SweepConfig { replicas: 1 }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// A trajectory frame every this many simulated time units (0: none).
    pub trajectory_every: f64,
    pub trajectory_format: TrajectoryFormat,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            trajectory_every: 0.0,
            trajectory_format: TrajectoryFormat::Xyz,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RunConfig {
    /// Base seed of the run's random numbers.
    pub seed: u64,
    /// The clock at the start (box, plate, ball).
    pub start_time: f64,
    /// Stop after this many events in total (0: no limit).
    pub max_events: u64,
    /// Time run before averaging starts (τ in the box).
    pub equilibrate: f64,
    /// Averaging time after equilibration.
    pub duration: f64,
    /// Blocks for the block-average standard errors.
    pub blocks: u32,
    /// Clock of the temperature samples.
    pub sample_every: f64,
    /// Pan: samples (one per clock tick, from the start of averaging) that the velocity
    /// fields of Figs. 2 and 5 average over (0: no fields; the paper uses 400).
    pub field_snapshots: u64,
    /// Pan: record the momentum given to the bottom in the frame rotating with ωt over
    /// the whole averaging time (Fig. 6).
    pub bottom_map: bool,
    /// Write `checkpoint.bin` every this many simulated time units (0: never); `panflow
    /// run --resume DIR` continues from it. The engine is rebuilt from the checkpointed
    /// state at each one, so a resumed run repeats the uninterrupted run bit for bit.
    pub checkpoint_every: f64,
    /// How much checking runs alongside the physics: "cheap" or "full".
    pub invariants: Invariants,
    /// Pan: also sample the diagnostics of `observe::flow::diagnostics` (ω_r's
    /// sensitivity, gas criteria) on every sample.
    pub diagnostics: bool,
    /// Pan: sample the surface height and tangential velocity on rings, by azimuthal
    /// mode (`observe::surface`; spectra, sectors and lifetimes in surface_waves.json).
    pub surface_waves: bool,
    /// Pan: the stream function of the azimuthally averaged r–z flow and its roll cells
    /// (`observe::meridional`; stream_function.json).
    pub stream_function: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParticlesConfig {
    pub n: usize,
    /// Diameter σ in metres (pan; the box is in units of σ).
    pub diameter: f64,
    /// Mass in kilograms (pan).
    pub mass: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PanConfig {
    /// R/σ.
    pub radius_over_sigma: f64,
    /// Tilt γ of the pan normal, degrees.
    pub tilt_deg: f64,
    /// A_c/σ, radius of the orbit of the pan centre.
    pub orbit_over_sigma: f64,
    /// Lid height above the bottom along the normal, metres; 0: open pan.
    pub lid_height: f64,
    /// Φ used to define the layer depth H = Nσ³/(6ΦR²) (for h₀ = 0.75 H).
    pub volume_fraction: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlateConfig {
    /// Vertical amplitude A of the plate, metres (its height is A sin ωt).
    pub amplitude: f64,
    /// Side of the periodic square over the plate, in σ (`plate` scene).
    pub length_over_sigma: f64,
    /// Phase φ of the plate, degrees: its height is A sin(ωt + φ).
    pub phase_deg: f64,
    /// Restitution law of the floor.
    pub law: FloorLaw,
}

impl Default for PlateConfig {
    fn default() -> Self {
        PlateConfig {
            amplitude: 0.0005,
            length_over_sigma: 20.0,
            phase_deg: 0.0,
            law: FloorLaw::Eq7,
        }
    }
}

/// The `ball` scene's one sphere at the start.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BallConfig {
    /// Gap between the ball's lowest point and the plate's surface at `run.start_time`,
    /// metres (0: on the plate).
    pub height: f64,
    /// Velocity at `run.start_time`, m/s (lab frame).
    pub velocity: [f64; 3],
}

impl Default for BallConfig {
    fn default() -> Self {
        BallConfig {
            height: 0.04425,
            velocity: [0.0; 3],
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForcingConfig {
    /// f in Hz (ω = 2πf).
    pub frequency_hz: f64,
    /// Phase shift α_xz between orbit and precession, degrees.
    pub alpha_deg: f64,
    /// g in m/s².
    pub gravity: f64,
    /// Pan: beat frequency in Hz (Ω = 2π f_beat) of a slow modulation of the motion.
    pub beat_hz: f64,
    /// Pan: relative modulation ε of A_c and γ at the beat, `1 + ε sin Ωt` (0: none).
    pub beat_depth: f64,
    /// Pan: phase modulation δ at the beat in radians, `ωt + δ(1 − cos Ωt)` (0: none).
    pub beat_phase_rad: f64,
}

impl Default for PanConfig {
    fn default() -> Self {
        PanConfig {
            radius_over_sigma: 12.5,
            tilt_deg: 1.5,
            orbit_over_sigma: 0.5,
            lid_height: 0.0,
            volume_fraction: 0.58,
        }
    }
}

impl Default for ForcingConfig {
    fn default() -> Self {
        ForcingConfig {
            frequency_hz: 25.5,
            alpha_deg: 144.0,
            gravity: 9.81,
            beat_hz: 0.0,
            beat_depth: 0.0,
            beat_phase_rad: 0.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BoxConfig {
    /// η = N π σ³ / (6 L³).
    pub packing_fraction: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CollisionConfig {
    pub model: CollisionModel,
    /// Constant normal restitution `e` of the box (1: elastic).
    pub restitution: f64,
    /// ε of Eq. 7 for particle–particle collisions (pan).
    pub epsilon: f64,
    /// ε of Eq. 7 for the bottom's one-parameter law, evaluated at |u| (pan).
    pub bottom_epsilon: f64,
    /// The pan bottom's law: the paper's, or Walton's with friction.
    pub bottom_law: BottomLaw,
    /// Normal restitution against the side wall and lid (pan).
    pub wall_restitution: f64,
    /// TC model contact duration t_c (s; τ in the box), Luding & McNamara (1998): a pair,
    /// side-wall or lid contact within t_c of a participant's previous such contact is
    /// elastic and smooth (0: off). A numerical regularisation, not in the paper: it keeps
    /// a bed pressed against a wall out of inelastic collapse. 1e-6 s leaves the paper's
    /// flow states unchanged; 1e-5 s and above change them (`perf/pan.md`).
    pub tc_time: f64,
    /// TC model at walls (pan bottom, side wall, lid, plate, ball floor) in its velocity
    /// form (s): no bounce leaves a wall slower than g·t/2 in the normal direction, and a
    /// bottom bounce slower than that as a whole is not scaled (0: off). A sphere resting
    /// on a floor that accelerates downwards more slowly than g, or pressed against the
    /// orbiting side wall, would otherwise see contacts at ever shorter intervals until
    /// the clock stops; this bounds its bounce rate at about 1/t.
    pub wall_tc_time: f64,
    /// Friction coefficient of the Walton model.
    pub mu: f64,
    /// Rolling tangential restitution `β₀` (Walton), or the constant `β` (rough).
    pub beta0: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EngineConfig {
    pub kind: EngineKind,
    /// Half-width of the neighbour shell, in particle diameters.
    pub shell: f64,
    /// Calendar buckets per year (0: next power of two ≥ N, ≥ 4·N in large systems).
    pub n_buckets: usize,
    /// Calendar bucket width (0: from the initial event rate).
    pub bucket_width: f64,
    /// Target events per bucket when the width is chosen or re-tuned.
    pub events_per_bucket: f64,
    /// Contact tolerance of the moving-wall root search, in σ: a wall contact is reported
    /// at most this far before it happens, never after.
    pub root_tolerance: f64,
    /// Threads of one run's event loop (0: all cores).
    pub threads: usize,
    /// Sector engine: 0 chooses, 1 is the serial loop, k ≥ 2 runs k sectors.
    pub sectors: usize,
    /// Testing the sector engine: events of one sector by which the interior runs past the
    /// earliest border event (0: up to it).
    pub zone_lag: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitConfig {
    pub kind: InitKind,
    /// Extended XYZ file for `kind = "file"`.
    pub file: String,
    /// Lubachevsky–Stillinger growth rate of the diameter, σ per τ, for `kind = "random"`.
    pub compress_rate: f64,
    /// Pan: seconds the poured bed settles in the pan at rest before the forcing starts.
    pub settle_time: f64,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            scene: SceneKind::Pan,
            run: RunConfig::default(),
            particles: ParticlesConfig::default(),
            box_: BoxConfig::default(),
            pan: PanConfig::default(),
            plate: PlateConfig::default(),
            ball: BallConfig::default(),
            forcing: ForcingConfig::default(),
            collisions: CollisionConfig::default(),
            engine: EngineConfig::default(),
            init: InitConfig::default(),
            output: OutputConfig::default(),
            sweep: SweepConfig::default(),
        }
    }
}

impl Default for RunConfig {
    fn default() -> Self {
        RunConfig {
            seed: 1,
            start_time: 0.0,
            max_events: 0,
            equilibrate: 2.0,
            duration: 1.0,
            blocks: 20,
            sample_every: 0.001,
            field_snapshots: 0,
            bottom_map: false,
            checkpoint_every: 0.0,
            invariants: Invariants::Cheap,
            diagnostics: false,
            surface_waves: false,
            stream_function: false,
        }
    }
}

impl Default for ParticlesConfig {
    fn default() -> Self {
        ParticlesConfig {
            n: 2175,
            diameter: 0.0115,
            mass: 0.0009,
        }
    }
}

impl Default for BoxConfig {
    fn default() -> Self {
        BoxConfig {
            packing_fraction: 0.3,
        }
    }
}

impl Default for CollisionConfig {
    fn default() -> Self {
        CollisionConfig {
            model: CollisionModel::Walton,
            restitution: 1.0,
            epsilon: 0.6,
            bottom_epsilon: 0.8,
            bottom_law: BottomLaw::Paper,
            wall_restitution: 1.0,
            tc_time: 1e-6,
            wall_tc_time: 1e-4,
            mu: 0.5,
            beta0: 0.35,
        }
    }
}

impl Default for EngineConfig {
    fn default() -> Self {
        EngineConfig {
            kind: EngineKind::Lazy,
            // The engine's DEFAULT_SHELL and DEFAULT_EVENTS_PER_BUCKET (a test of
            // run::params keeps them equal).
            shell: 0.2,
            n_buckets: 0,
            bucket_width: 0.0,
            events_per_bucket: 4.0,
            root_tolerance: 1e-12,
            threads: 0,
            sectors: 0,
            zone_lag: 0.0,
        }
    }
}

impl Default for InitConfig {
    fn default() -> Self {
        InitConfig {
            kind: InitKind::Pour,
            file: String::new(),
            compress_rate: 0.02,
            settle_time: 0.0,
        }
    }
}

impl Config {
    /// Parse TOML text, apply `key=value` overrides, check names, types and ranges.
    pub fn from_toml(text: &str, overrides: &[String]) -> Result<Config> {
        let mut table: toml::Table = toml::from_str(text).context("config is not valid TOML")?;
        for o in overrides {
            apply_override(&mut table, o)?;
        }
        check_known_keys(&table)?;
        // serde_path_to_error names the dotted field whose value has the wrong type.
        let cfg: Config = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| anyhow!("config field `{}`: {}", e.path(), e.inner().message()))?;
        validate(&cfg)?;
        Ok(cfg)
    }

    pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<Config> {
        let text = match path {
            Some(p) => {
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?
            }
            None => DEFAULT_CONFIG.to_string(),
        };
        Config::from_toml(&text, overrides)
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }
}

/// `a.b.c=value`: the value is read as TOML (numbers, booleans, quoted strings), and as
/// a bare string when it is not valid TOML (so `engine.kind=reference` works).
fn apply_override(table: &mut toml::Table, o: &str) -> Result<()> {
    let (key, raw) = o
        .split_once('=')
        .ok_or_else(|| anyhow!("--set {o:?}: expected key=value"))?;
    let key = key.trim();
    let raw = raw.trim();
    let value = match toml::from_str::<toml::Table>(&format!("v = {raw}")) {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.to_string()),
    };
    let parts: Vec<&str> = key.split('.').collect();
    if parts.iter().any(|p| p.is_empty()) {
        bail!("--set {o:?}: malformed key");
    }
    let mut cur = table;
    for p in &parts[..parts.len() - 1] {
        cur = cur
            .entry(p.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()))
            .as_table_mut()
            .ok_or_else(|| anyhow!("--set {key}: `{p}` is not a table"))?;
    }
    cur.insert(parts[parts.len() - 1].to_string(), value);
    Ok(())
}

/// Refuse keys the config does not have, naming them by their dotted path.
fn check_known_keys(table: &toml::Table) -> Result<()> {
    let known = toml::Value::try_from(Config::default()).expect("default config serialises");
    fn walk(user: &toml::Table, known: &toml::Table, prefix: &str) -> Result<()> {
        for (k, v) in user {
            let path = if prefix.is_empty() {
                k.clone()
            } else {
                format!("{prefix}.{k}")
            };
            match known.get(k) {
                None => {
                    let mut names: Vec<&String> = known.keys().collect();
                    names.sort();
                    bail!(
                        "unknown config field `{path}` (known here: {})",
                        names
                            .iter()
                            .map(|s| s.as_str())
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                }
                Some(toml::Value::Table(kt)) => match v {
                    toml::Value::Table(ut) => walk(ut, kt, &path)?,
                    _ => bail!("config field `{path}` must be a table"),
                },
                Some(_) => {
                    if v.is_table() {
                        bail!("config field `{path}` is a value, not a table");
                    }
                }
            }
        }
        Ok(())
    }
    walk(table, known.as_table().expect("table"), "")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn embedded_default_parses() {
        Config::load(None, &[]).unwrap();
    }

    #[test]
    fn overrides_and_unknown_keys() {
        let c = Config::from_toml(
            "",
            &["engine.kind=reference".into(), "particles.n=500".into()],
        )
        .unwrap();
        assert_eq!(c.engine.kind, EngineKind::Reference);
        assert_eq!(c.particles.n, 500);
        let e = Config::from_toml("", &["engine.knd=lazy".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("engine.knd"), "{e}");
        let e = Config::from_toml("[run]\nsede = 3\n", &[])
            .unwrap_err()
            .to_string();
        assert!(e.contains("run.sede"), "{e}");
    }

    #[test]
    fn wrong_types_and_ranges_name_the_field() {
        let e = Config::from_toml("", &["box.packing_fraction=0.9".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("box.packing_fraction"), "{e}");
        let e = Config::from_toml("", &["run.duration=abc".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("duration"), "{e}");
        let e = Config::from_toml("", &["run.duration=nan".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("run.duration"), "{e}");
        let e = Config::from_toml("", &["particles.n=-4".into()])
            .unwrap_err()
            .to_string();
        assert!(e.contains("n"), "{e}");
    }
}
