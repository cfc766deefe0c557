//! What a table of replicated points says beyond each point: how far the replicas'
//! spread exceeds the runs' own block errors, pooled over the points of one regime, and
//! the errors that follow for each point's mean.
//!
//! A point of K runs has an error from their spread, but from K − 1 degrees of freedom:
//! with K = 3, one point in ten has a spread below a third of its true one by chance, and
//! a fit weighted by such errors leans on those points. Pooled, the ratio
//! `r = √(Σ sd² / Σ block²)` over a regime's points (each sd the replicas' standard
//! deviation, each block the mean of their block errors) has the degrees of freedom of
//! all of them, and `r · block / √K` is a point's error with the spread's scale and the
//! block error's shape across the regime. A regime is one frequency and one state class
//! (heap, toroidal either way, gas): the run-to-run scatter differs between them
//! (`docs/reproduction.md`, "Replicas"), and a creeping bed at Γ < 1 is a frequency of
//! its own.

use serde::Serialize;

use super::phase_row::PhaseRow;
use super::state::FlowState;
use crate::observe::BlockStats;

/// Fewest points a regime pools over; a smaller one takes its state class's ratio over
/// every frequency (with 3 replicas, 4 points give 8 degrees of freedom: the ratio to
/// about 25%).
pub const MIN_POOLED_POINTS: usize = 4;

/// A state class whose replicas scatter alike.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Class {
    Heap,
    Toroidal,
    Gas,
}

impl Class {
    pub fn of(s: FlowState) -> Class {
        match s {
            FlowState::Heap => Class::Heap,
            FlowState::ToroidalInward | FlowState::ToroidalOutward => Class::Toroidal,
            FlowState::Gas => Class::Gas,
        }
    }
}

/// One regime's pooled ratio of the replicas' standard deviation to their block error.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RegimeRatio {
    /// The frequency, or `None` for the class over every frequency.
    pub frequency_hz: Option<f64>,
    pub class: Class,
    pub points: usize,
    pub omega_t: f64,
    pub omega_r: f64,
}

/// The sums a ratio pools: per quantity Σ sd² and Σ block².
#[derive(Clone, Copy, Default)]
struct Sums {
    points: usize,
    t: [f64; 2],
    r: [f64; 2],
}

impl Sums {
    fn add(&mut self, row: &PhaseRow) {
        let Some(rep) = row.replicas.filter(|r| r.count >= 2) else {
            return;
        };
        let k = (rep.count as f64).sqrt();
        // The row's error is the replicas' sd over √K.
        let (sd_t, sd_r) = (row.omega_t.stderr * k, row.omega_r.stderr * k);
        let ok = |x: f64, y: f64| x.is_finite() && y.is_finite() && y > 0.0;
        if !(ok(sd_t, rep.omega_t_block_stderr) && ok(sd_r, rep.omega_r_block_stderr)) {
            return;
        }
        self.points += 1;
        self.t[0] += sd_t * sd_t;
        self.t[1] += rep.omega_t_block_stderr.powi(2);
        self.r[0] += sd_r * sd_r;
        self.r[1] += rep.omega_r_block_stderr.powi(2);
    }

    fn ratio(&self, frequency_hz: Option<f64>, class: Class) -> RegimeRatio {
        RegimeRatio {
            frequency_hz,
            class,
            points: self.points,
            omega_t: (self.t[0] / self.t[1]).sqrt(),
            omega_r: (self.r[0] / self.r[1]).sqrt(),
        }
    }
}

const CLASSES: [Class; 3] = [Class::Heap, Class::Toroidal, Class::Gas];

/// The pooled ratios of a table: each state class over every frequency (frequency
/// `None`), then each (frequency, class) with at least one replicated point, frequencies
/// rising. Empty when no point has two runs.
pub fn regime_ratios(rows: &[PhaseRow]) -> Vec<RegimeRatio> {
    let mut fs: Vec<f64> = rows.iter().map(|r| r.frequency_hz).collect();
    fs.sort_by(f64::total_cmp);
    fs.dedup();
    let pool = |f: Option<f64>, c: Class| {
        let mut s = Sums::default();
        rows.iter()
            .filter(|r| Class::of(r.state) == c && f.is_none_or(|f| r.frequency_hz == f))
            .for_each(|r| s.add(r));
        (s.points > 0).then(|| s.ratio(f, c))
    };
    let all = CLASSES.iter().filter_map(|&c| pool(None, c));
    let each = fs
        .iter()
        .flat_map(|&f| CLASSES.iter().filter_map(move |&c| pool(Some(f), c)));
    all.chain(each).collect()
}

/// The ratio that applies to `row`: its frequency's and class's where that pools at
/// least [`MIN_POOLED_POINTS`], else its class's over every frequency.
pub fn ratio_for<'a>(ratios: &'a [RegimeRatio], row: &PhaseRow) -> Option<&'a RegimeRatio> {
    let class = Class::of(row.state);
    ratios
        .iter()
        .find(|r| {
            r.class == class
                && r.frequency_hz == Some(row.frequency_hz)
                && r.points >= MIN_POOLED_POINTS
        })
        .or_else(|| {
            ratios
                .iter()
                .find(|r| r.class == class && r.frequency_hz.is_none())
        })
}

/// The rows with each replicated point's ω errors replaced by the pooled ones,
/// `r · block / √K` (rows of one run, or of a regime without a ratio, as they were).
pub fn pooled(rows: &[PhaseRow]) -> Vec<PhaseRow> {
    let ratios = regime_ratios(rows);
    rows.iter()
        .map(|row| {
            let (Some(rep), Some(r)) = (
                row.replicas.filter(|r| r.count >= 2),
                ratio_for(&ratios, row),
            ) else {
                return row.clone();
            };
            let k = (rep.count as f64).sqrt();
            let with = |s: BlockStats, ratio: f64, block: f64| BlockStats {
                stderr: ratio * block / k,
                ..s
            };
            PhaseRow {
                omega_t: with(row.omega_t, r.omega_t, rep.omega_t_block_stderr),
                omega_r: with(row.omega_r, r.omega_r, rep.omega_r_block_stderr),
                ..row.clone()
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::phase_row::ReplicaStats;

    fn point(f: f64, alpha: f64, state: FlowState, sd: f64, block: f64) -> PhaseRow {
        let k = 3.0f64;
        let stats = |mean: f64| BlockStats {
            mean,
            stderr: sd / k.sqrt(),
            blocks: 3,
        };
        PhaseRow {
            frequency_hz: f,
            alpha_deg: alpha,
            omega_t: stats(-1.0),
            omega_r: stats(0.5),
            bed_height_over_sigma: 2.0,
            bed_height_p95_over_sigma: 3.0,
            layer_depth_over_sigma: 4.0,
            state,
            tangential: "against",
            events: 1,
            wall_seconds: 1.0,
            steadiness: None,
            replicas: Some(ReplicaStats {
                count: 3,
                omega_t_block_stderr: block,
                omega_r_block_stderr: 2.0 * block,
                state_agreement: 1.0,
                tangential_agreement: 1.0,
            }),
        }
    }

    #[test]
    fn replicas_pool_their_spread_by_frequency_and_state() {
        use FlowState::*;
        // At 20 Hz, four toroidal points whose sd is twice, and one whose sd is six
        // times its block error: pooled, √((4·4 + 36)/5) = √10.4 of the block error for
        // ω_t (its block error is `block`) and half that for ω_r (block error 2·block).
        let mut rows: Vec<PhaseRow> = (0..4)
            .map(|k| point(20.0, 18.0 * k as f64, ToroidalInward, 0.2, 0.1))
            .collect();
        rows.push(point(20.0, 90.0, ToroidalOutward, 0.6, 0.1));
        // Two heaps at 20 Hz (too few to pool alone) and four at 10 Hz.
        rows.push(point(20.0, 200.0, Heap, 0.1, 0.1));
        rows.push(point(20.0, 220.0, Heap, 0.1, 0.1));
        rows.extend((0..4).map(|k| point(10.0, 18.0 * k as f64, Heap, 0.3, 0.1)));
        let ratios = regime_ratios(&rows);
        let find = |f: Option<f64>, c: Class| {
            *ratios
                .iter()
                .find(|r| r.frequency_hz == f && r.class == c)
                .unwrap()
        };
        let t20 = find(Some(20.0), Class::Toroidal);
        assert_eq!(t20.points, 5);
        assert!((t20.omega_t - 10.4f64.sqrt()).abs() < 1e-12, "{t20:?}");
        assert!(
            (t20.omega_r - 0.5 * 10.4f64.sqrt()).abs() < 1e-12,
            "{t20:?}"
        );
        // Heaps over every frequency: (2·1 + 4·9)/6.
        let heaps = find(None, Class::Heap);
        assert!((heaps.omega_t - (38.0f64 / 6.0).sqrt()).abs() < 1e-12);
        assert_eq!(find(Some(10.0), Class::Heap).points, 4);

        let p = pooled(&rows);
        // A toroidal point at 20 Hz: its error is the regime's ratio times its block
        // error over √3, whatever its own spread said.
        let e = |row: &PhaseRow| row.omega_t.stderr;
        assert!((e(&p[4]) - 10.4f64.sqrt() * 0.1 / 3f64.sqrt()).abs() < 1e-12);
        assert_eq!(e(&p[0]), e(&p[4]));
        // The 20 Hz heaps borrow the heaps' ratio over all frequencies; the 10 Hz ones
        // pool their own (3).
        assert!((e(&p[5]) - (38.0f64 / 6.0).sqrt() * 0.1 / 3f64.sqrt()).abs() < 1e-12);
        assert!((e(&p[7]) - 3.0 * 0.1 / 3f64.sqrt()).abs() < 1e-12);
        // Means untouched.
        assert_eq!(p[4].omega_t.mean, rows[4].omega_t.mean);
        // A table of single runs pools nothing and keeps its errors.
        let single: Vec<PhaseRow> = rows
            .iter()
            .map(|r| PhaseRow {
                replicas: None,
                ..r.clone()
            })
            .collect();
        assert!(regime_ratios(&single).is_empty());
        assert_eq!(pooled(&single), single);
    }
}
