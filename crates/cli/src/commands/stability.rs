//! `springbench stability`: where each method is stable and accurate, and how it fails.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use clap::Args as ClapArgs;
use serde::Serialize;
use springbench_core::AnyScene;
use springbench_core::estimate::StageKind;
use springbench_core::stability::{StabilityGrid, critical_time_steps, log_space, stability_map_cancellable};

use crate::Failure;
use crate::output::{OutputDir, csv_bytes, json_bytes};

/// Map every method over a wide grid of time steps, stiffnesses and iteration counts and
/// classify each run: `ok` (at rest, max error ≤ tolerance × exact sag), `inaccurate` (at
/// rest, error above), `no-rest` (bounded, still moving at the horizon) or `diverged`
/// (non-finite state or energy above the blow-up bound, with the time). Writes
/// stability.csv, stability.json, one heat map per method (stability-METHOD.png/.svg:
/// dt × k, a panel per iteration count, the explicit limit 2/ω_max dashed) and
/// stability.md/.html (largest ok dt per method and k, and the maps); with --critical-dt,
/// also the critical time step of every (method, stiffness, iterations) found by
/// bisection, into critical_dt.csv.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench stability                                   # the full map, into out/stability\n  \
    springbench stability --methods symplectic-euler --critical-dt\n  \
    springbench stability --dt-range 1e-3,1e-1,5 --stiffness 1e3,1e6 --iterations 20\n  \
    springbench stability --scene cloth --methods xpbd,backward-euler --dt 0.01,0.001 --stiffness 1e3 --iterations 5")]
pub struct Args {
    /// Methods, comma separated [default: all but reference].
    #[arg(long, value_delimiter = ',')]
    methods: Option<Vec<String>>,
    /// Iteration counts for every method that has them [default: 1,5,20,100].
    #[arg(long, value_delimiter = ',')]
    iterations: Option<Vec<usize>>,
    /// Time steps (s: seconds, a fraction `1/60` or a frame rate `60fps`), comma separated [default: 7 log-spaced from 1e-4 to 1e-1].
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, conflicts_with = "dt_range", value_parser = crate::scene_args::parse_dt)]
    dt: Option<Vec<f64>>,
    /// Time steps as MIN,MAX,COUNT, log-spaced.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    dt_range: Option<Vec<f64>>,
    /// Stiffnesses (N/m), comma separated [default: 1e2,1e3,…,1e8].
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    stiffness: Option<Vec<f64>>,
    /// Rope nodes [default: 10].
    #[arg(long, conflicts_with = "scene")]
    nodes: Option<usize>,
    /// Map this scene instead of the rope: a builder spec (`cloth`, `cloth:nx=20,ny=20`,
    /// `block:n=4`; see `run --help`), rebuilt at each stiffness (its structural springs;
    /// shear and bend keep their ratios). The sag is measured along y.
    #[arg(long, value_name = "SPEC")]
    scene: Option<String>,
    /// Simulated time limit per run (s) [default: 20].
    #[arg(long, allow_negative_numbers = true)]
    horizon: Option<f64>,
    /// `ok` needs max error ≤ this × the exact sag [default: 0.05].
    #[arg(long, allow_negative_numbers = true)]
    tolerance: Option<f64>,
    /// Divergence bound F: a run diverges when its energy above the exact equilibrium exceeds F × (the energy available above it at the start + Σ m·|g|·(extent + 1 m)/10) [default: 10].
    #[arg(long, allow_negative_numbers = true)]
    blow_up_factor: Option<f64>,
    /// Kinetic energy below which a run may be at rest (J), absolute; it wins over the scene's own [default: the scene's, min(1e-3 J × S/S_rope, 2 % of the energy its fall releases): exactly 1e-3 J on the study's rope, 1.74e-5 J on the default block; docs/rest-rule.md].
    #[arg(long, allow_negative_numbers = true)]
    rest_threshold: Option<f64>,
    /// How long Ek must stay below the threshold (s) [default: 1].
    #[arg(long, allow_negative_numbers = true)]
    settle: Option<f64>,
    /// Also bisect the critical time step of every (method, stiffness, iterations).
    #[arg(long)]
    critical_dt: bool,
    /// Steps each critical-dt probe runs before it counts as stable.
    #[arg(long, default_value_t = 2000)]
    critical_steps: usize,
    /// Worker threads, at most 256 [default: all cores]. Results do not depend on it.
    #[arg(long)]
    jobs: Option<usize>,
    /// Output folder.
    #[arg(long, default_value = "out/stability")]
    out: PathBuf,
    /// Skip the heat-map charts (stability.csv, .json, .md and .html are still written).
    #[arg(long)]
    no_charts: bool,
    /// Refuse runs of more steps than this (horizon / dt) [default: 1e8].
    #[arg(long, allow_negative_numbers = true)]
    max_steps: Option<f64>,
    /// Refuse runs whose estimated memory exceeds this (GiB), sparse factors' fill-in and
    /// option-sized buffers included [default: 8].
    #[arg(long, allow_negative_numbers = true, value_name = "GiB")]
    max_memory: Option<f64>,
    /// Refuse runs of more work than this: iterations summed over all steps (XPBD's
    /// iterations x substeps, the reference's internal RK4 steps) [default: 1e10].
    #[arg(long, allow_negative_numbers = true)]
    max_work: Option<f64>,
    /// Refuse to start (exit code 2) when the estimate printed before the map (a short
    /// probe of every run: the scene's equilibrium at each stiffness, a few steps of each
    /// method, its fixed point's contraction; with --critical-dt the bisections) exceeds
    /// this wall time (s); the message names the stages and the flags that shorten them.
    /// See docs/estimate.md.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    budget: Option<f64>,
}

/// The map's estimate: its sweep ([`springbench_core::estimate::probe`] of the plan
/// [`stability_map`] runs) and, with --critical-dt, each (method, stiffness, iterations)
/// bisection's runs ([`springbench_core::estimate::critical_runs`] from 0.05 × the
/// explicit limit to 10 s) of --critical-steps steps, the step timed at the explicit limit.
fn estimate(args: &Args, grid: &StabilityGrid) -> Result<springbench_core::estimate::Estimate, Failure> {
    use springbench_core::estimate::{StageKind, critical_runs, probe, probe_method};
    let threads = args.jobs.unwrap_or_else(rayon::current_num_threads);
    let methods = springbench_core::Methods::builtin();
    let plan = springbench_core::sweep::SweepPlan::new(&grid.sweep_grid(&methods), grid.given.as_ref(), &methods)?;
    let mut e = probe(&plan, &methods, threads)?;
    if !args.critical_dt {
        return Ok(e);
    }
    fn typed<const D: usize>(
        e: &mut springbench_core::estimate::Estimate,
        scene: &springbench_core::Scene<D>,
        grid: &StabilityGrid,
        steps: f64,
    ) -> Result<(), Failure> {
        let methods = springbench_core::Methods::builtin();
        // Within the map's memory limit: refused here, before the factor is built.
        springbench_core::simulation::check_equilibrium_memory(&springbench_core::Footprint::new(scene), &grid.limits)?;
        let exact = springbench_core::equilibrium(scene)?.positions;
        let limit = 2.0 / springbench_core::spectrum::max_angular_frequency(scene, &exact);
        let runs = critical_runs(0.05 * limit, 10.0, 1e-3);
        for method in &grid.methods {
            let counts: Vec<Option<usize>> = if springbench_core::method_info(method)?.has_option("iterations") {
                grid.iterations.iter().map(|&n| Some(n)).collect()
            } else {
                vec![None]
            };
            for n in counts {
                let options = methods.iteration_options(method, n)?;
                let p = probe_method(scene, method, &options, limit, None, &methods)?;
                e.add(StageKind::CriticalDt, runs * steps, runs * (p.build_s + steps * p.step_s));
            }
        }
        Ok(())
    }
    let start = Instant::now();
    for &k in &grid.stiffnesses {
        match grid.scene_at(k)? {
            AnyScene::Planar(s) => typed(&mut e, &s, grid, args.critical_steps as f64)?,
            AnyScene::Spatial(s) => typed(&mut e, &s, grid, args.critical_steps as f64)?,
        }
    }
    e.probe_s += start.elapsed().as_secs_f64();
    Ok(e)
}

/// What shortens each stage of the map.
fn remedy(kind: springbench_core::estimate::StageKind) -> String {
    use springbench_core::estimate::StageKind;
    match kind {
        StageKind::Cells | StageKind::FixedPoints => {
            "fewer --methods, --iterations, --dt or --stiffness, or a shorter --horizon".into()
        }
        StageKind::Equilibrium => "fewer --stiffness or a smaller scene".into(),
        other => crate::estimate::default_remedy(other),
    }
}

impl Args {
    fn grid(&self) -> Result<StabilityGrid, Failure> {
        let mut g = StabilityGrid::default();
        if let Some(m) = &self.methods {
            g.methods = m.iter().map(|s| s.trim().to_string()).collect();
        }
        if let Some(i) = &self.iterations {
            g.iterations = i.clone();
        }
        if let Some(v) = &self.dt {
            g.time_steps = v.clone();
        }
        if let Some(r) = &self.dt_range {
            match r.as_slice() {
                &[lo, hi, n] if n >= 1.0 && n.fract() == 0.0 && lo > 0.0 && hi >= lo => {
                    // Counted before the axis is built: 1e12 values would not fit in memory.
                    springbench_core::Limits::check_axis("time_steps (--dt-range COUNT)", n)?;
                    g.time_steps = log_space(lo, hi, n as usize)
                }
                _ => {
                    return Err(Failure::input(format!(
                        "--dt-range {r:?}: expected MIN,MAX,COUNT with 0 < MIN <= MAX"
                    )));
                }
            }
        }
        if let Some(v) = &self.stiffness {
            g.stiffnesses = v.clone();
        }
        g.nodes = self.nodes.unwrap_or(g.nodes);
        if let Some(spec) = &self.scene {
            if !springbench_core::spec::is_builder_spec(spec) {
                return Err(Failure::input(format!(
                    "--scene {spec}: not a scene builder spec (known: {}; e.g. cloth:nx=20)",
                    springbench_core::spec::BUILDERS.join(", ")
                )));
            }
            g.scene = Some(crate::scene_args::parse_spec(spec)?);
        }
        g.horizon = self.horizon.unwrap_or(g.horizon);
        g.tolerance = self.tolerance.unwrap_or(g.tolerance);
        g.blow_up_factor = self.blow_up_factor.unwrap_or(g.blow_up_factor);
        g.rest_threshold = self.rest_threshold.or(g.rest_threshold);
        g.settle = self.settle.unwrap_or(g.settle);
        g.limits = crate::scene_args::limits_from(self.max_memory, self.max_steps, self.max_work)?;
        g.validate(&springbench_core::Methods::builtin())?;
        springbench_core::Limits::check_jobs(self.jobs)?;
        if self.critical_steps == 0 {
            return Err(Failure::input("--critical-steps 0: must be at least 1"));
        }
        if self.critical_dt {
            // Checked before the map runs, not after it.
            g.limits.check_steps_of(self.critical_steps as f64, "--critical-steps, each critical-dt probe")?;
        }
        Ok(g)
    }
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    let grid = args.grid()?;
    // Before any work: the estimate, and --budget.
    let estimate = estimate(&args, &grid)?;
    crate::estimate::preflight("stability", &estimate, args.budget, &remedy)?;
    let out = OutputDir::open(&args.out, "stability")?;
    let mut map_part = estimate.clone();
    map_part.stages.retain(|s| s.kind != StageKind::CriticalDt);
    // Redrawn every 200 ms (not only when a run ends), with the steps the runs have taken.
    let steps = Arc::new(AtomicU64::new(0));
    let bar = crate::output::progress_bar(&format!(
        "{{spinner}} stability {{bar:30}} {{pos}}/{{len}} runs (est. {}), {{elapsed}} elapsed{{msg}}",
        crate::estimate::seconds(map_part.wall_s())
    ));
    if let Some(bar) = &bar {
        bar.enable_steady_tick(std::time::Duration::from_millis(200));
    }
    let progress = |done: usize, total: usize| {
        if let Some(bar) = &bar {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        }
    };
    let start = Instant::now();
    let counting = springbench_core::Cancel::never().counting(steps.clone());
    let registry = springbench_core::Methods::builtin();
    let follower = crate::estimate::follow_steps(bar.as_ref(), steps, None);
    let rows = stability_map_cancellable(&grid, args.jobs, &progress, &registry, &counting);
    drop(follower);
    if let Some(bar) = &bar {
        bar.finish_and_clear();
    }
    let rows = rows?;
    out.write("stability.csv", &csv_bytes(&rows)?)?;
    #[derive(Serialize)]
    struct Json<'a, T: Serialize> {
        grid: &'a StabilityGrid,
        rows: &'a [T],
    }
    out.write("stability.json", &json_bytes(&Json { grid: &grid, rows: &rows }))?;
    let maps = if args.no_charts { Vec::new() } else { crate::charts::stability::render(&rows, &out)? };
    let section = super::stability_report::section(&rows, &maps, &args.out)?;
    eprintln!(
        "springbench: {} runs in {:.1} s; wrote {}",
        rows.len(),
        start.elapsed().as_secs_f64(),
        args.out.join("stability.csv").display()
    );
    // Bisected before the pages are written, so that they hold its results too.
    let critical = if args.critical_dt {
        let start = Instant::now();
        let line = crate::estimate::StageLine::start(
            "stability",
            "critical dt (bisections)",
            estimate.stage(StageKind::CriticalDt).map(|s| s.seconds),
            None,
        );
        let critical = critical_time_steps(&grid, args.critical_steps, &springbench_core::Methods::builtin());
        drop(line);
        let critical = critical?;
        out.write("critical_dt.csv", &csv_bytes(&critical)?)?;
        eprintln!(
            "springbench: critical time steps of {} configurations in {:.1} s; wrote {}",
            critical.len(),
            start.elapsed().as_secs_f64(),
            args.out.join("critical_dt.csv").display()
        );
        Some(critical)
    } else {
        None
    };
    let (critical_md, critical_html) = critical.as_deref().map_or((String::new(), String::new()), critical_section);
    let write = |name: &str, text: &str| out.write(name, text.as_bytes()).map(|_| ());
    let header = crate::player::header_line();
    write("stability.md", &format!("# springbench stability map\n\n{header}\n\n{}{critical_md}", section.markdown))?;
    // Styled like report.html (its style sheet), with the same header line.
    write(
        "stability.html",
        &format!(
            "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>springbench stability</title>\
             <style>{}{}</style></head><body>\n<h1>springbench stability map</h1>\n<p class=\"small\" id=\"run-info\">{}</p>\n\
             {}{critical_html}</body></html>\n",
            super::report::CSS,
            crate::player::CSS,
            crate::html::esc(&header),
            section.html
        ),
    )?;
    out.remove_stale()?;
    Ok(())
}

/// The critical time steps as a Markdown and an HTML table.
fn critical_section(rows: &[springbench_core::stability::CriticalRow]) -> (String, String) {
    use std::fmt::Write as _;
    let header = [
        "method",
        "iterations",
        "stiffness (N/m)",
        "critical dt (s)",
        "largest stable dt (s)",
        "2/ω_max (s)",
        "ratio",
        "runs",
    ];
    let intro = "Critical time step of every (method, stiffness, iterations) from the scene's initial state, by \
                 bisection in log dt (critical_dt.csv): the geometric mean of the largest stable and the smallest \
                 diverging dt; – where nothing in range diverged. Ratio: to the explicit limit 2/ω_max.";
    let fmt = |v: Option<f64>| v.map_or("–".to_string(), |v| format!("{v:.3e}"));
    let table: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.method.clone(),
                r.iterations.map_or("–".into(), |n| n.to_string()),
                crate::charts::short(r.stiffness_n_per_m),
                fmt(r.critical_dt_s),
                fmt(Some(r.stable_dt_s)),
                fmt(Some(r.explicit_limit_dt_s)),
                r.ratio_to_explicit_limit.map_or("–".into(), |v| format!("{v:.3}")),
                r.runs.to_string(),
            ]
        })
        .collect();
    let mut md = format!(
        "\n## Critical time steps\n\n{intro}\n\n| {} |\n|{}\n",
        header.join(" | "),
        "---|".repeat(header.len())
    );
    let mut html = format!(
        "<h2 id=\"critical-dt\">Critical time steps</h2>\n<p class=\"small\">{}</p>\n<div class=\"scroll\"><table><thead><tr>{}</tr></thead><tbody>\n",
        crate::html::esc(intro),
        header.iter().map(|h| format!("<th>{}</th>", crate::html::esc(h))).collect::<String>()
    );
    for row in &table {
        let _ = writeln!(md, "| {} |", row.join(" | "));
        let _ = writeln!(
            html,
            "<tr>{}</tr>",
            row.iter().map(|c| format!("<td>{}</td>", crate::html::esc(c))).collect::<String>()
        );
    }
    html += "</tbody></table></div>\n";
    (md, html)
}
