//! Resource limits ([`Limits`]): what a run, sweep or stability map may use, checked
//! before it starts. In the model layer because the scene builders check their size
//! against them; [`crate::run`](mod@crate::run) re-exports them where they used to live.

use crate::error::Error;

/// Resource limits: what a run, sweep or stability map may use before it starts. Every
/// entry point checks them up front and refuses with an error naming the parameter, the
/// estimate and the limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Most time steps one run may take (default 1e8, `--max-steps`).
    pub max_steps: f64,
    /// Most memory one run or scene may need, estimated (bytes, default 8 GiB, `--max-memory`).
    pub max_memory: f64,
    /// Most work one run may do: iterations summed over its steps, as
    /// [`crate::StepReport::iterations`] counts them (Newton, solver and local/global
    /// iterations, XPBD's iterations × substeps, the reference's internal RK4 steps; 1 a
    /// step for one-shot methods). Estimated before the run (steps × the method's work
    /// per step, [`crate::method::Resources`]) and counted during it (default 1e10,
    /// `--max-work`).
    pub max_work: f64,
}

/// Most worker threads a sweep or stability map may use (`--jobs`, `jobs=`): each is a
/// thread with its own stack and runs one cell at a time with that cell's memory; beyond
/// a few per core they only add memory and contention (results do not depend on it).
pub const MAX_JOBS: usize = 256;

/// Most values on one axis of a sweep or stability map (time steps, stiffnesses,
/// iteration counts, methods, scenes): refused before the axis is built.
pub const MAX_AXIS: usize = 10_000;

/// Most cells one sweep or stability map may have (the product of its axes): each is a
/// row kept in memory and on disk.
pub const MAX_CELLS: f64 = 1e6;

impl Default for Limits {
    fn default() -> Self {
        Self { max_steps: 1e8, max_memory: 8.0 * (1u64 << 30) as f64, max_work: 1e10 }
    }
}

impl Limits {
    /// Bytes an integrator and its scene need, estimated generously for the largest
    /// (Newton's sparse matrix, its factor and scratch, D × D blocks per node and spring):
    /// 16 doubles per degree of freedom and per spring coordinate.
    pub fn integrator_bytes(nodes: usize, springs: usize, dimension: usize) -> f64 {
        16.0 * 8.0 * (nodes as f64 * dimension as f64 + springs as f64 * dimension as f64)
    }

    /// Refuses `steps` above the limit.
    pub fn check_steps(&self, steps: f64, horizon: f64, dt: f64) -> Result<(), Error> {
        self.check_steps_of(steps, &format!("horizon {horizon} s / time step {dt} s"))
    }

    /// Refuses `steps` above the limit, `from` naming the parameters they come from (a
    /// caller whose time limit is not called `horizon`, e.g. an animation's duration ×
    /// speed, names its own).
    pub fn check_steps_of(&self, steps: f64, from: &str) -> Result<(), Error> {
        if steps.is_nan() || steps > self.max_steps {
            return Err(Error::Limit {
                what: format!("steps ({from})"),
                estimate: format!("{steps:.3e}"),
                limit: format!("{:.3e} (raise with --max-steps, or max_steps= in Python)", self.max_steps),
            });
        }
        Ok(())
    }

    /// Refuses a run of `method` of `steps` steps of `work_per_step` work units each
    /// (see [`Limits::max_work`]) above the work limit, or a single step above it.
    pub fn check_work(&self, method: &str, steps: f64, work_per_step: f64, dt: f64) -> Result<(), Error> {
        let work = steps * work_per_step;
        if work.is_nan() || work > self.max_work {
            return Err(Error::Limit {
                what: format!(
                    "work of {method} (steps {steps:.3e} at time step {dt} s x {work_per_step:.3e} iterations per step, \
                     counting substeps and internal steps)"
                ),
                estimate: format!("{work:.3e} iterations"),
                limit: format!("{:.3e} (raise with --max-work, or max_work= in Python)", self.max_work),
            });
        }
        Ok(())
    }

    /// Refuses an axis `name` of `count` values above [`MAX_AXIS`], before it is built.
    pub fn check_axis(name: &str, count: f64) -> Result<(), Error> {
        if count.is_nan() || count > MAX_AXIS as f64 {
            return Err(Error::Limit {
                what: format!("values on the {name} axis"),
                estimate: format!("{count:.3e}"),
                limit: format!("{MAX_AXIS} (split the grid into several sweeps)"),
            });
        }
        Ok(())
    }

    /// Refuses a grid of `cells` cells above [`MAX_CELLS`].
    pub fn check_cells(cells: f64, axes: &str) -> Result<(), Error> {
        if cells.is_nan() || cells > MAX_CELLS {
            return Err(Error::Limit {
                what: format!("cells ({axes})"),
                estimate: format!("{cells:.3e}"),
                limit: format!("{MAX_CELLS:.0e} (split the grid into several sweeps)"),
            });
        }
        Ok(())
    }

    /// Refuses `jobs` worker threads above [`MAX_JOBS`] (or 0).
    pub fn check_jobs(jobs: Option<usize>) -> Result<(), Error> {
        match jobs {
            Some(0) => Err(Error::parameter("jobs", 0, "must be at least 1")),
            Some(j) if j > MAX_JOBS => Err(Error::Limit {
                what: "jobs (worker threads)".into(),
                estimate: j.to_string(),
                limit: format!("{MAX_JOBS} (a thread per job; more than a few per core only adds memory)"),
            }),
            _ => Ok(()),
        }
    }

    /// Refuses an estimated `bytes` above the memory limit.
    pub fn check_memory(&self, what: &str, bytes: f64) -> Result<(), Error> {
        if bytes.is_nan() || bytes > self.max_memory {
            return Err(Error::Limit {
                what: format!("memory of the {what}"),
                estimate: format_bytes(bytes),
                limit: format!("{} (raise with --max-memory, or max_memory= in Python)", format_bytes(self.max_memory)),
            });
        }
        Ok(())
    }
}

/// `1.5 GiB`-style text.
pub fn format_bytes(bytes: f64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB", "PiB"];
    let mut v = bytes;
    let mut u = 0;
    while v >= 1024.0 && u + 1 < units.len() {
        v /= 1024.0;
        u += 1;
    }
    format!("{v:.1} {}", units[u])
}
