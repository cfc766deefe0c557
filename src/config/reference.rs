//! Every config field a user can set: its unit, what it allows and what it means. The
//! one list that validation checks ranges against and `docs/config.md` is generated
//! from (`panflow config --reference`); a test fails when the loader accepts a field
//! that is not listed here, or the page is out of date.

use super::Config;

/// What a field accepts.
#[derive(Clone, Copy, Debug)]
pub enum Allowed {
    /// A finite number in `lo..hi`, each end included unless marked open.
    Real {
        lo: f64,
        hi: f64,
        lo_open: bool,
        hi_open: bool,
    },
    /// A whole number in `lo..=hi`.
    Int {
        lo: u64,
        hi: u64,
    },
    /// Three finite numbers, each in `lo..=hi`.
    Vector {
        lo: f64,
        hi: f64,
    },
    /// One of these words.
    Choice(&'static [&'static str]),
    Bool,
    /// Any text (a path).
    Text,
}

/// One field of the config.
#[derive(Clone, Copy, Debug)]
pub struct Field {
    /// Dotted name, as in `--set name=value`.
    pub name: &'static str,
    pub unit: &'static str,
    pub allowed: Allowed,
    pub doc: &'static str,
}

const fn closed(lo: f64, hi: f64) -> Allowed {
    Allowed::Real {
        lo,
        hi,
        lo_open: false,
        hi_open: false,
    }
}

/// `(lo, hi]`: strictly positive quantities.
const fn above(lo: f64, hi: f64) -> Allowed {
    Allowed::Real {
        lo,
        hi,
        lo_open: true,
        hi_open: false,
    }
}

const fn int(lo: u64, hi: u64) -> Allowed {
    Allowed::Int { lo, hi }
}

const SECONDS: &str = "s (τ in the box)";

pub const FIELDS: &[Field] = &[
    Field {
        name: "scene",
        unit: "",
        allowed: Allowed::Choice(&["pan", "box", "plate", "ball"]),
        doc: "What to simulate: the vibrated pan of Baran et al. (2007), a periodic box of \
              hard spheres (reduced units σ = m = kT = 1), a vibrated flat plate with \
              periodic sides, or one ball on a vibrated plate.",
    },
    Field {
        name: "run.seed",
        unit: "",
        allowed: int(0, i64::MAX as u64),
        doc: "Base seed of the run's random numbers (a sweep derives each point's seed \
              from it and the point's f and α).",
    },
    Field {
        name: "run.max_events",
        unit: "events",
        allowed: int(0, i64::MAX as u64),
        doc: "Stop after this many events in all (0: no limit). A truncated run says so \
              in summary.json.",
    },
    Field {
        name: "run.start_time",
        unit: SECONDS,
        allowed: closed(0.0, 1e12),
        doc: "The clock at the start of the run (box, plate and ball scenes; the pan \
              starts at 0 after a pour, or at its start file's Time). The plate's phase at \
              the start is ω·start_time + φ.",
    },
    Field {
        name: "run.equilibrate",
        unit: SECONDS,
        allowed: closed(0.0, 1e12),
        doc: "Time run before averaging starts.",
    },
    Field {
        name: "run.duration",
        unit: SECONDS,
        allowed: closed(0.0, 1e12),
        doc: "Averaging time after equilibration.",
    },
    Field {
        name: "run.blocks",
        unit: "",
        allowed: int(2, u32::MAX as u64),
        doc: "Blocks of equal length for the block-average standard errors.",
    },
    Field {
        name: "run.sample_every",
        unit: SECONDS,
        allowed: above(0.0, 1e12),
        doc: "Clock of the samples (pan: ω_t, ω_r, bed height; box: temperatures).",
    },
    Field {
        name: "run.field_snapshots",
        unit: "samples",
        allowed: int(0, i64::MAX as u64),
        doc: "Pan: samples, from the start of averaging, that the velocity fields of \
              Figs. 2 and 5 average over (0: no fields; the paper uses 400).",
    },
    Field {
        name: "run.bottom_map",
        unit: "",
        allowed: Allowed::Bool,
        doc: "Pan: record the momentum given to the bottom in the frame rotating with ωt \
              over the averaging time (Fig. 6) and the zone-of-contact angle θ₀.",
    },
    Field {
        name: "run.checkpoint_every",
        unit: SECONDS,
        allowed: closed(0.0, 1e12),
        doc: "Write checkpoint.bin every this many simulated time units (0: never), in \
              every scene; `panflow run --resume DIR` continues from it with exactly the \
              events and final_state_hash of an uninterrupted run.",
    },
    Field {
        name: "run.invariants",
        unit: "",
        allowed: Allowed::Choice(&["cheap", "full"]),
        doc: "cheap: overlap depth at every collision, a clock that never runs backwards, \
              escapes every 100 samples, always on. full: also at every sample (every \
              tick of the run's clock) a NaN scan, \
              a full overlap scan, every particle inside, the calendar against the \
              particles. A violation stops the run naming it and writes \
              violation_state.xyz.",
    },
    Field {
        name: "run.diagnostics",
        unit: "",
        allowed: Allowed::Bool,
        doc: "Pan: also sample, on the sample clock, ω_r about other circles (r₀, h₀), \
              about the measured bed height, in the pan's frame and without the spheres \
              nearest the circle; ω_t in the pan's frame; and gas criteria (the fraction \
              of spheres above 2H and 4H, the vertical granular temperature, the density's \
              decay length, the measured bed height); and the heap's orientation (the \
              centre of its upper half from the pan's centre). In summary.json's \
              `diagnostics`, with block errors, and block by block in \
              `diagnostics_blocks`.",
    },
    Field {
        name: "run.surface_waves",
        unit: "",
        allowed: Allowed::Bool,
        doc: "Pan: sample, on the sample clock, the surface height (the top layer's mean \
              lab height) and the tangential velocity in 32 sectors of three rings about \
              the pan's centre (0.25–0.5R, 0.5–0.75R, 0.75–R), by azimuthal mode m = 0–8. \
              surface_waves.json holds each mode's space–time spectrum, its time mean in \
              the lab and in the frame turning with the orbit (sectors) with errors, its \
              lifetime and noise floor; summary.json's `surface_waves` the strongest.",
    },
    Field {
        name: "run.stream_function",
        unit: "",
        allowed: Allowed::Bool,
        doc: "Pan: the stream function Ψ(ρ, ζ) of the azimuthally averaged flow in the \
              pan's frame (particles per second through the cylinder of radius ρ below \
              height ζ), on σ/2 cells with block errors, and its roll cells (sense, place, \
              strength against the strongest) in stream_function.json and summary.json's \
              `roll_cells`.",
    },
    Field {
        name: "particles.n",
        unit: "spheres",
        allowed: int(1, 100_000_000),
        doc: "Number of spheres N (2175 in the paper).",
    },
    Field {
        name: "particles.diameter",
        unit: "m",
        allowed: above(0.0, 1e3),
        doc: "Diameter σ (pan, plate, ball; the box is in units of σ).",
    },
    Field {
        name: "particles.mass",
        unit: "kg",
        allowed: above(0.0, 1e6),
        doc: "Mass m of one sphere (pan, plate, ball).",
    },
    Field {
        name: "box.packing_fraction",
        unit: "",
        allowed: above(0.0, 0.740_480_489_693_061),
        doc: "η = Nπσ³/(6L³) of the box; at most 0.64 (random close packing) unless \
              `init.kind = \"fcc\"`, which reaches π/√18.",
    },
    Field {
        name: "pan.radius_over_sigma",
        unit: "σ",
        allowed: closed(1.0, 1e4),
        doc: "Pan radius R/σ (12.5 in the paper).",
    },
    Field {
        name: "pan.tilt_deg",
        unit: "degrees",
        allowed: Allowed::Real {
            lo: 0.0,
            hi: 45.0,
            lo_open: false,
            hi_open: true,
        },
        doc: "Tilt γ of the pan's normal, which precesses at ω (1.5° in the paper).",
    },
    Field {
        name: "pan.orbit_over_sigma",
        unit: "σ",
        allowed: closed(0.0, 1e3),
        doc: "Radius A_c/σ of the orbit of the pan's centre (0.5 in the paper).",
    },
    Field {
        name: "pan.lid_height",
        unit: "m",
        allowed: closed(0.0, 1e3),
        doc: "Height of a flat lid above the bottom along the normal (0: open pan); at \
              least 2σ, and high enough for N spheres below it at random close packing.",
    },
    Field {
        name: "pan.volume_fraction",
        unit: "",
        allowed: above(0.0, 0.74),
        doc: "Φ in the paper's layer depth H = Nσ³/(6ΦR²), which places the ω_r circle \
              at h₀ = 0.75H.",
    },
    Field {
        name: "plate.amplitude",
        unit: "m",
        allowed: closed(0.0, 1e3),
        doc: "Vertical amplitude A of the plate (its height is A sin ωt).",
    },
    Field {
        name: "plate.length_over_sigma",
        unit: "σ",
        allowed: closed(3.0, 1e5),
        doc: "Side of the periodic square over the plate (plate scene).",
    },
    Field {
        name: "plate.phase_deg",
        unit: "°",
        allowed: closed(-360.0, 360.0),
        doc: "Phase φ of the plate: its height is A sin(ωt + φ) (plate and ball scenes).",
    },
    Field {
        name: "ball.height",
        unit: "m",
        allowed: closed(0.0, 1e3),
        doc: "Ball scene: gap between the ball's lowest point and the plate's surface at \
              run.start_time (0: on the plate, e.g. leaving it). A start inside the plate \
              is refused.",
    },
    Field {
        name: "ball.velocity",
        unit: "m/s",
        allowed: Allowed::Vector { lo: -1e3, hi: 1e3 },
        doc: "Ball scene: the ball's velocity [vx, vy, vz] at run.start_time (lab frame; \
              horizontal components for a sliding test). \"Leave the plate at phase φ with \
              speed u\": ball.height = 0, ball.velocity = [0, 0, u], plate.phase_deg = φ.",
    },
    Field {
        name: "plate.law",
        unit: "",
        allowed: Allowed::Choice(&["eq7", "constant"]),
        doc: "Restitution of the plate: Eq. 7 at |u| with collisions.bottom_epsilon, or \
              constant collisions.restitution.",
    },
    Field {
        name: "forcing.frequency_hz",
        unit: "Hz",
        allowed: closed(0.0, 1e5),
        doc: "Frequency f of the orbit and the precession (ω = 2πf; 25.5 Hz at the \
              paper's toroidal point).",
    },
    Field {
        name: "forcing.alpha_deg",
        unit: "degrees",
        allowed: closed(-360.0, 720.0),
        doc: "Phase shift α_xz between the orbit and the precession (144° at the \
              paper's toroidal point).",
    },
    Field {
        name: "forcing.gravity",
        unit: "m/s²",
        allowed: above(0.0, 1e4),
        doc: "Gravitational acceleration g.",
    },
    Field {
        name: "forcing.beat_hz",
        unit: "Hz",
        allowed: closed(0.0, 1e5),
        doc: "Pan: frequency f_b of a beat on the motion (Ω = 2πf_b; at most \
              forcing.frequency_hz). The pure sinusoid when beat_depth and beat_phase_rad \
              are both 0 (the default).",
    },
    Field {
        name: "forcing.beat_depth",
        unit: "",
        allowed: closed(0.0, 0.5),
        doc: "Pan: relative modulation ε of the orbit A_c and the tilt γ at the beat: \
              both scaled by 1 + ε sin Ωt. Two tones f and f + f_b of relative amplitude \
              ε give beat_depth = beat_phase_rad = ε.",
    },
    Field {
        name: "forcing.beat_phase_rad",
        unit: "radians",
        allowed: closed(0.0, 1.0),
        doc: "Pan: phase modulation δ at the beat: the orbit's and the precession's \
              phase ωt becomes ωt + δ(1 − cos Ωt).",
    },
    Field {
        name: "collisions.model",
        unit: "",
        allowed: Allowed::Choice(&["walton", "rough", "smooth"]),
        doc: "Box pair law: Walton (β = min(β₀, −1 + 3.5μ(1+e)v_n/v_t)), rough \
              (constant β = beta0) or smooth (no spin). The pan always uses Walton.",
    },
    Field {
        name: "collisions.restitution",
        unit: "",
        allowed: closed(0.0, 1.0),
        doc: "Constant normal restitution e of the box and of the constant plate law \
              (1: elastic).",
    },
    Field {
        name: "collisions.epsilon",
        unit: "",
        allowed: closed(0.0, 1.0),
        doc: "ε of Eq. 7 for particle–particle collisions in the pan (0.6 in the paper).",
    },
    Field {
        name: "collisions.bottom_epsilon",
        unit: "",
        allowed: closed(0.0, 1.0),
        doc: "ε of Eq. 7 for the bottom's one-parameter law, at |u| (0.8 in the paper).",
    },
    Field {
        name: "collisions.bottom_law",
        unit: "",
        allowed: Allowed::Choice(&["paper", "walton"]),
        doc: "Pan bottom: paper (the one-parameter law, v_rel' = e(|u|)[u − 2(u·n)n] with \
              ε = collisions.bottom_epsilon, spin unchanged) or walton (Walton's operator \
              against the moving bottom: e(v_n) of Eq. 7 with bottom_epsilon, Coulomb \
              friction collisions.mu and collisions.beta0; not in the paper, for the \
              controlled test of the 5 Hz creep).",
    },
    Field {
        name: "collisions.wall_restitution",
        unit: "",
        allowed: closed(0.0, 1.0),
        doc: "Normal restitution against the side wall and the lid (1 in the paper).",
    },
    Field {
        name: "collisions.tc_time",
        unit: SECONDS,
        allowed: closed(0.0, 1.0),
        doc: "TC model (Luding & McNamara 1998): a pair, side-wall or lid contact within \
              t_c of a participant's previous one is elastic and smooth (0: off). Keeps \
              constant-e runs out of inelastic collapse; 1e-6 s leaves the paper's states \
              unchanged, 1e-5 s and above change them (perf/pan.md).",
    },
    Field {
        name: "collisions.wall_tc_time",
        unit: "s",
        allowed: closed(0.0, 1.0),
        doc: "TC model at floors and walls, velocity form: no bounce leaves a wall slower \
              than g·t/2 in the normal direction (0: off). Bounds the bounce rate of a \
              sphere resting on a floor at about 1/t.",
    },
    Field {
        name: "collisions.mu",
        unit: "",
        allowed: closed(0.0, 1e6),
        doc: "Friction coefficient μ of the Walton model (0.5 in the paper).",
    },
    Field {
        name: "collisions.beta0",
        unit: "",
        allowed: closed(-1.0, 1.0),
        doc: "Rolling tangential restitution β₀ of the Walton model (0.35 in the paper), \
              or the constant β of the rough model.",
    },
    Field {
        name: "engine.kind",
        unit: "",
        allowed: Allowed::Choice(&["lazy", "reference"]),
        doc: "lazy (Lubachevsky: only an event's participants move) or reference (every \
              particle advanced at every event; for checks and speed ratios).",
    },
    Field {
        name: "engine.shell",
        unit: "σ",
        allowed: above(0.0, 10.0),
        doc: "Half-width of the neighbour shell (0.2σ: fastest at N = 15000 and in the \
              box, perf/pan.md).",
    },
    Field {
        name: "engine.n_buckets",
        unit: "buckets",
        allowed: int(0, 1 << 28),
        doc: "Calendar buckets (0: the next power of two ≥ N, ≥ 4·N when the particle records exceed 1 MiB).",
    },
    Field {
        name: "engine.bucket_width",
        unit: SECONDS,
        allowed: closed(0.0, 1e12),
        doc: "Calendar bucket width (0: from the initial event rate and events_per_bucket).",
    },
    Field {
        name: "engine.events_per_bucket",
        unit: "events",
        allowed: above(0.0, 1e6),
        doc: "Target events per calendar bucket when the width is chosen.",
    },
    Field {
        name: "engine.root_tolerance",
        unit: "σ",
        allowed: closed(1e-15, 1e-3),
        doc: "Contact tolerance of the moving-wall root search: a wall contact is found \
              at most this far before it happens, never after (perf/accuracy.md).",
    },
    Field {
        name: "engine.threads",
        unit: "threads",
        allowed: int(0, 1024),
        doc: "Threads of the sector engine (0: all cores; more than the cores run as the \
              cores, since a descheduled thread would stall the superstep it is waited \
              for in; at most one per sector, and one under engine.zone_lag). The results \
              do not depend on it: the same events, bit for bit, on any number of threads.",
    },
    Field {
        name: "engine.sectors",
        unit: "sectors",
        allowed: int(0, 4096),
        doc: "0: the run chooses between the serial loop and the sector engine by the \
              measured rule of perf/zones.md (printed, and in summary.json); 1: the \
              serial loop; k >= 2: the sector engine with k sectors (at most 63; slabs or \
              a k-d split of the box, wedges of equal load in the pan), whatever the \
              thread count: each sector's interior events run on the serial loop's own \
              code from a calendar of its own, up to the earliest border-zone event, the \
              sectors' interiors on engine.threads threads at once, then the border \
              zone's pieces (perf/zones.md). Every sector count gives the serial loop's \
              events, bit for bit.",
    },
    Field {
        name: "engine.zone_lag",
        unit: "events",
        allowed: closed(0.0, 1e9),
        doc: "Testing the sector engine: how far the interior of a sector runs past the earliest \
              border event, in events of one sector (0: up to it, which keeps the serial \
              order). A lag lets border events find spheres that ran ahead of them: the \
              violations, counted in summary.json, each repaired from a checkpoint taken \
              at the stretch's start (a full copy of the state) by redoing the span in the \
              serial order. Exact, and slow: for testing the repair.",
    },
    Field {
        name: "init.kind",
        unit: "",
        allowed: Allowed::Choice(&["pour", "fcc", "random", "file"]),
        doc: "Start: poured and settled (pan, plate, ball), an FCC lattice or a \
              compressed random packing (box), or an extended XYZ file.",
    },
    Field {
        name: "init.file",
        unit: "path",
        allowed: Allowed::Text,
        doc: "Extended XYZ file for init.kind = \"file\" (from panflow or another code: \
              needs pos; reads velo, omega, radius and Time when present). The pan \
              continues at the file's Time, so the pan is in the pose it was written in.",
    },
    Field {
        name: "init.compress_rate",
        unit: "σ/τ",
        allowed: above(0.0, 10.0),
        doc: "Lubachevsky–Stillinger growth rate of the diameter for init.kind = \
              \"random\".",
    },
    Field {
        name: "init.settle_time",
        unit: "s",
        allowed: closed(0.0, 1e6),
        doc: "Pan: seconds the poured bed settles in the pan at rest before the forcing \
              starts.",
    },
    Field {
        name: "output.trajectory_every",
        unit: SECONDS,
        allowed: closed(0.0, 1e12),
        doc: "Write every sphere's position, velocity, spin, radius and id every this \
              many simulated time units from the start of the run, in every scene (0: no \
              trajectory). The box's and the plate's frames carry their periodic cell.",
    },
    Field {
        name: "output.trajectory_format",
        unit: "",
        allowed: Allowed::Choice(&["xyz", "vtk", "lammps"]),
        doc: "xyz: trajectory.xyz, extended XYZ with the time in each comment line (OVITO, \
              ASE). vtk: trajectory/frame_NNNNNN.vtp (PolyData) indexed by trajectory.pvd \
              (ParaView). lammps: trajectory.lammpstrj, LAMMPS dump custom text.",
    },
    Field {
        name: "sweep.replicas",
        unit: "runs",
        allowed: int(1, 1 << 20),
        doc: "Independent runs per state point of a sweep (panflow sweep --replicas K). \
              Each run's seed comes from run.seed, the point and the replica's index alone; \
              replica 0 keeps the point's own seed and folder. With K >= 2, phase.csv gives \
              per point the mean over replicas, the standard error from their spread beside \
              their mean block error, and the fraction that agree on the state and the \
              tangential direction (a point whose replicas disagree is labelled mixed); \
              runs.csv has each run's row. A single run ignores it.",
    },
];

/// The value of a dotted field in a config's TOML form.
pub fn lookup<'a>(tree: &'a toml::Value, name: &str) -> Option<&'a toml::Value> {
    name.split('.').try_fold(tree, |v, part| v.get(part))
}

fn show(x: u64) -> String {
    if x == i64::MAX as u64 {
        "2^63−1".into()
    } else {
        format!("{x}")
    }
}

impl Allowed {
    /// The allowed values in words, as the docs and the error messages show them.
    pub fn describe(&self) -> String {
        match *self {
            Allowed::Real {
                lo,
                hi,
                lo_open,
                hi_open,
            } => format!(
                "{}{lo}, {hi}{}",
                if lo_open { "(" } else { "[" },
                if hi_open { ")" } else { "]" }
            ),
            Allowed::Int { lo, hi } => format!("{lo} … {}", show(hi)),
            Allowed::Vector { lo, hi } => format!("3 numbers, each in [{lo}, {hi}]"),
            Allowed::Choice(words) => words
                .iter()
                .map(|w| format!("`{w}`"))
                .collect::<Vec<_>>()
                .join(", "),
            Allowed::Bool => "`true`, `false`".into(),
            Allowed::Text => "text".into(),
        }
    }
}

/// `docs/config.md`: every field with its default, unit, allowed values and meaning.
pub fn markdown() -> String {
    let defaults = toml::Value::try_from(Config::default()).expect("the default serialises");
    let mut out = String::from(
        "# Config reference\n\n\
         Generated by `panflow config --reference` from the code's own field list \
         (`src/config/reference.rs`); a test fails when the two differ. Set a field in a \
         TOML file (`[section]` then `key = value`) or with `--set section.key=value`. \
         Unknown fields, wrong types and values outside the allowed range are refused \
         before any work, with the field named. `panflow config` prints the full config \
         with every default.\n\n\
         | field | default | unit | allowed | meaning |\n|---|---|---|---|---|\n",
    );
    for f in FIELDS {
        let v = lookup(&defaults, f.name).expect("every listed field has a default");
        let default = match v {
            toml::Value::String(s) if s.is_empty() => "\"\"".to_string(),
            toml::Value::String(s) => format!("`{s}`"),
            other => format!("`{other}`"),
        };
        out += &format!(
            "| `{}` | {default} | {} | {} | {} |\n",
            f.name,
            f.unit,
            f.allowed.describe(),
            f.doc
        );
    }
    out
}
