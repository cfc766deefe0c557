//! The config's words translated into the engine's and the files' parameters: the one
//! place where `config`, a leaf, meets `engine` and `io`.

use crate::config::{self, Config};
use crate::engine::{EngineKind, EngineParams, QueueParams};
use crate::io::trajectory::Format;

/// What the engine is told of a config besides the physics.
pub fn engine_params(cfg: &Config) -> EngineParams {
    EngineParams {
        kind: match cfg.engine.kind {
            config::EngineKind::Lazy => EngineKind::Lazy,
            config::EngineKind::Reference => EngineKind::Reference,
        },
        queue: QueueParams {
            n_buckets: cfg.engine.n_buckets,
            bucket_width: cfg.engine.bucket_width,
            events_per_bucket: cfg.engine.events_per_bucket,
        },
        shell: cfg.engine.shell,
        contact_duration: cfg.collisions.tc_time,
        sectors: cfg.engine.sectors,
        threads: cfg.engine.threads,
        zone_lag: cfg.engine.zone_lag,
    }
}

/// The trajectory writer's format for `output.trajectory_format`.
pub fn trajectory_format(f: config::TrajectoryFormat) -> Format {
    match f {
        config::TrajectoryFormat::Xyz => Format::Xyz,
        config::TrajectoryFormat::Vtk => Format::Vtk,
        config::TrajectoryFormat::Lammps => Format::Lammps,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_configs_engine_defaults_are_the_engines() {
        let p = engine_params(&Config::default());
        let d = EngineParams::default();
        assert_eq!(p.kind, d.kind);
        assert_eq!(p.shell, crate::engine::DEFAULT_SHELL);
        assert_eq!(
            p.queue.events_per_bucket,
            crate::engine::DEFAULT_EVENTS_PER_BUCKET
        );
        assert_eq!((p.queue.n_buckets, p.queue.bucket_width), (0, 0.0));
    }
}
