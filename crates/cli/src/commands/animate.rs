//! `springbench animate`: runs side by side as an animated GIF or PNG (core runs the
//! panels, springbench-render draws and encodes them; this writes the bytes).

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::time::Instant;

use clap::Args as ClapArgs;
use springbench_core::animation::{self, AnimationOptions, PanelSpec};
use springbench_core::estimate::StageKind;
use springbench_core::{AnyScene, Methods, Scene};
use springbench_render::animation::{Format, render};

use crate::Failure;
use crate::scene_args::SceneArgs;

/// Render one run or several side by side (a grid of panels, one per method × iteration
/// count × time step, each with its label, simulated time and Ek), with the `reference`
/// motion as a faint grey ghost in each panel, to an animated GIF or PNG (APNG). Ropes in
/// 2-D are drawn in their plane; 3-D scenes (`--dim 3`, 3-D scene files) through a fixed
/// orthographic camera, far springs thinner and paler. With no flags: the study's dynamics
/// (rope, k 1e3, dt 0.01, every method at its middle iteration count, the reference among
/// them) to out/dynamics.gif. Same inputs, same bytes.
#[derive(ClapArgs, Debug)]
#[command(after_help = "Examples:\n  \
    springbench animate --out docs                              # docs/dynamics.gif, the study's dynamics\n  \
    springbench animate --stiffness 1e6 --out out/dynamics-k1e6.gif\n  \
    springbench animate --methods xpbd,pbd --iterations xpbd=5,20 --dt 0.01,0.001 --format png --out out/xpbd.png\n  \
    springbench animate --dim 3 --methods backward-euler --speed 0.5 --fps 30 --out out/rope3d.gif")]
pub struct Args {
    /// Methods, comma separated [default: the study's seven, the reference among them].
    #[arg(long, visible_alias = "method", value_delimiter = ',')]
    methods: Option<Vec<String>>,
    /// Iteration counts: METHOD=N,N,… for one method (repeatable) or N,N,… for every method
    /// that takes iterations [default: the study's middle count of each].
    #[arg(long, value_name = "[METHOD=]N,N")]
    iterations: Vec<String>,
    /// Time steps (s: seconds, a fraction `1/60` or a frame rate `60fps`), comma separated; one panel per method, count and time step.
    #[arg(long, value_delimiter = ',', allow_hyphen_values = true, default_value = "0.01", value_parser = crate::scene_args::parse_dt)]
    dt: Vec<f64>,
    #[command(flatten)]
    scene: SceneArgs,
    /// Frames per second of playback (at most 100: GIF delays are centiseconds).
    #[arg(long, allow_negative_numbers = true, default_value_t = 25.0)]
    fps: f64,
    /// Playback duration (s).
    #[arg(long, allow_negative_numbers = true, default_value_t = 5.0)]
    duration: f64,
    /// Simulated seconds per second of playback (0.5 = half speed).
    #[arg(long, allow_negative_numbers = true, default_value_t = 1.0)]
    speed: f64,
    /// Image size WIDTHxHEIGHT (px) of the whole grid [default: 960x480].
    #[arg(long, default_value = "960x480", allow_hyphen_values = true)]
    size: String,
    /// Panels per row [default: a near 3:2 grid].
    #[arg(long, allow_negative_numbers = true)]
    columns: Option<usize>,
    /// Leave out the reference ghost.
    #[arg(long)]
    no_ghost: bool,
    /// gif or png (animated PNG); comma separated for both [default: from --out's
    /// extension, else gif].
    #[arg(long, value_delimiter = ',')]
    format: Option<Vec<String>>,
    /// Output file (.gif or .png), or a folder to write dynamics.gif (or .png) into.
    #[arg(long, default_value = "out")]
    out: PathBuf,
    /// Refuse to start (exit code 2) when the estimate printed before the work (a short
    /// probe: a few steps of every panel's method and of the reference ghost, two frames
    /// rendered and encoded) exceeds this wall time (s); the message names the stages and
    /// the flags that shorten them. See docs/estimate.md.
    #[arg(long, value_name = "SECONDS", allow_negative_numbers = true)]
    budget: Option<f64>,
}

/// The animation's estimate: each panel's run and the reference ghost (a few steps
/// probed, times the steps of duration × speed), and its frames (two frames of a tiny
/// animation of the same panels rendered and encoded in each format, per frame, times the
/// frame count). Panels run in parallel; frames are drawn on the threads too.
fn estimate<const D: usize>(
    scene: &Scene<D>,
    panels: &[PanelSpec],
    options: &AnimationOptions,
    targets: &[(PathBuf, Format)],
) -> Result<springbench_core::estimate::Estimate, Failure> {
    use springbench_core::estimate::{Estimate, StageKind, probe_method};
    let start = Instant::now();
    let mut e = Estimate::new(rayon::current_num_threads());
    let methods = springbench_core::Methods::builtin();
    let seconds = options.simulated_seconds();
    for p in panels {
        let probe = probe_method(scene, &p.method, &p.options, p.time_step, None, &methods)?;
        let steps = (seconds / p.time_step).floor().max(1.0);
        e.add(StageKind::Panels, steps, probe.build_s + steps * probe.step_s);
    }
    if options.ghost {
        // The ghost's time step, as animation::tracks picks it.
        let dt = panels.iter().map(|p| p.time_step).fold(f64::INFINITY, f64::min).min(0.01);
        let none = springbench_core::MethodOptions::new();
        let probe = probe_method(scene, "reference", &none, dt, None, &methods)?;
        let steps = (seconds / dt).floor().max(1.0);
        e.add(StageKind::Reference, steps, probe.build_s + steps * probe.step_s);
    }
    let frames = options.frame_count() as f64;
    let two = AnimationOptions { duration: 2.0 / options.fps, ..options.clone() };
    let (tracks, reference) = animation::tracks(scene, panels, &two, &methods)?;
    for (_, format) in targets {
        let t = Instant::now();
        render(scene, &tracks, reference.as_ref(), &two, *format, &|_, _| {}, &methods)?;
        let per = t.elapsed().as_secs_f64() / two.frame_count() as f64;
        e.add(StageKind::Frames, 0.0, per * frames);
    }
    e.probe_s = start.elapsed().as_secs_f64();
    Ok(e)
}

fn remedy(kind: springbench_core::estimate::StageKind) -> String {
    use springbench_core::estimate::StageKind;
    match kind {
        StageKind::Reference => "leave out the reference ghost (--no-ghost)".into(),
        other => crate::estimate::default_remedy(other),
    }
}

/// `WIDTHxHEIGHT`.
fn parse_size(text: &str) -> Result<(u32, u32), Failure> {
    let bad = || Failure::input(format!("--size {text}: expected WIDTHxHEIGHT in pixels, e.g. 960x480"));
    let (w, h) = text.split_once(['x', 'X']).ok_or_else(bad)?;
    let parse = |s: &str| s.trim().parse::<i64>().map_err(|_| bad());
    let (w, h) = (parse(w)?, parse(h)?);
    if w <= 0 || h <= 0 {
        return Err(Failure::input(format!("--size {text}: width and height must be > 0 pixels")));
    }
    Ok((u32::try_from(w).map_err(|_| bad())?, u32::try_from(h).map_err(|_| bad())?))
}

/// The panels these flags describe (one rule with Python: [`animation::panels`]).
fn panels(args: &Args) -> Result<Vec<PanelSpec>, Failure> {
    let mut per_method = BTreeMap::new();
    let mut all = None;
    for text in &args.iterations {
        let (method, counts) = match text.split_once('=') {
            Some((m, c)) => (Some(m.trim().to_string()), c),
            None => (None, text.as_str()),
        };
        let counts = super::parse_counts(text, counts)?;
        match method {
            Some(m) => {
                per_method.insert(m, counts);
            }
            None => all = Some(counts),
        }
    }
    let methods = match &args.methods {
        Some(m) => m.iter().map(|s| s.trim().to_string()).collect(),
        None => springbench_core::study_methods().map(|m| m.name.to_string()).collect::<Vec<_>>(),
    };
    Ok(animation::panels(&methods, &per_method, all.as_deref(), &args.dt, &Methods::builtin())?)
}

/// The files to write: (path, format).
fn targets(args: &Args) -> Result<Vec<(PathBuf, Format)>, Failure> {
    let extension = args.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    let is_file = !is_folder(args);
    let formats = match &args.format {
        Some(list) => list
            .iter()
            .map(|f| Format::parse(f).map_err(|_| Failure::input(format!("--format {f}: expected gif or png"))))
            .collect::<Result<Vec<_>, _>>()?,
        None if is_file => vec![Format::parse(extension.as_deref().unwrap_or("gif"))?],
        None => vec![Format::Gif],
    };
    Ok(formats
        .into_iter()
        .map(|f| {
            let path = if is_file {
                args.out.with_extension(f.extension())
            } else {
                args.out.join(format!("dynamics.{}", f.extension()))
            };
            (path, f)
        })
        .collect())
}

/// Whether --out names a folder (no .gif/.png/.apng extension), as [`targets`] reads it.
fn is_folder(args: &Args) -> bool {
    let extension = args.out.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
    !matches!(extension.as_deref(), Some("gif" | "png" | "apng"))
}

/// Runs the subcommand.
pub fn main(args: Args) -> Result<(), Failure> {
    let (width, height) = parse_size(&args.size)?;
    let options = AnimationOptions {
        width,
        height,
        fps: args.fps,
        duration: args.duration,
        speed: args.speed,
        columns: args.columns,
        ghost: !args.no_ghost,
        limits: args.scene.limits()?,
        cancel: springbench_core::Cancel::never(),
    };
    options.validate().map_err(|e| Failure::input(flag_names(&e.to_string())))?;
    let panels = panels(&args)?;
    let scene = args.scene.load()?;
    let targets = targets(&args)?;
    // Checked before any run, so a bad path fails at once (exit code 2). Into a folder:
    // locked and listed in its manifest; to a named file: only that file is replaced, by
    // rename once it is complete (Ctrl-C keeps the old file whole).
    let folder = is_folder(&args).then(|| crate::output::OutputDir::open(&args.out, "animate")).transpose()?;
    if folder.is_none() {
        for (path, _) in &targets {
            crate::output::check_writable(path)?;
        }
    }
    let start = Instant::now();
    let encoded = match &scene {
        AnyScene::Planar(s) => render_all(s, &panels, &options, &targets, args.budget),
        AnyScene::Spatial(s) => render_all(s, &panels, &options, &targets, args.budget),
    }?;
    for ((path, format), bytes) in targets.iter().zip(&encoded) {
        match &folder {
            Some(out) => out.write(&format!("dynamics.{}", format.extension()), bytes)?,
            None => {
                crate::output::write_atomic(path, bytes)?;
                path.clone()
            }
        };
        eprintln!("springbench: wrote {} ({:.0} kB)", path.display(), bytes.len() as f64 / 1e3);
    }
    eprintln!(
        "springbench: {} panels, {} frames of {}x{} in {:.1} s",
        panels.len(),
        options.frame_count(),
        width,
        height,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Core's parameter names as the flags that set them.
fn flag_names(message: &str) -> String {
    message
        .replace("invalid width", "invalid --size width")
        .replace("invalid height", "invalid --size height")
        .replace("invalid fps", "invalid --fps")
        .replace("invalid duration", "invalid --duration")
        .replace("invalid speed", "invalid --speed")
        .replace("invalid columns", "invalid --columns")
}

fn render_all<const D: usize>(
    scene: &Scene<D>,
    panels: &[PanelSpec],
    options: &AnimationOptions,
    targets: &[(PathBuf, Format)],
    budget: Option<f64>,
) -> Result<Vec<Vec<u8>>, Failure> {
    let seconds = options.simulated_seconds();
    // Every panel checked before any runs (steps named by --duration x --speed, memory
    // with the factors' fill-in, work): core's check, which the runs repeat.
    let footprint = springbench_core::Footprint::new(scene);
    for p in panels {
        let run = springbench_core::RunOptions { horizon: seconds, limits: options.limits, ..Default::default() };
        options.limits.check_steps_of(
            run.max_steps(p.time_step),
            &format!("duration x speed {seconds} s / time step {} s", p.time_step),
        )?;
        run.check_method_on(&footprint, &p.method, p.time_step, &p.options)?;
    }
    let (columns, rows) = options.grid(panels.len());
    if options.width as usize / columns < 48 || options.height as usize / rows < 48 {
        return Err(Failure::input(format!(
            "--size {}x{}: too small for {} panels in {columns} columns and {rows} rows (48 px each at least)",
            options.width,
            options.height,
            panels.len()
        )));
    }
    // Before any run: the estimate, and --budget.
    let e = estimate(scene, panels, options, targets)?;
    crate::estimate::preflight("animate", &e, budget, &remedy)?;
    let mut runs = e.clone();
    runs.stages.retain(|s| s.kind != StageKind::Frames);
    let steps = Arc::new(AtomicU64::new(0));
    let expected =
        crate::estimate::stage_steps(&e, StageKind::Panels) + crate::estimate::stage_steps(&e, StageKind::Reference);
    let line = crate::estimate::StageLine::start(
        "animate",
        &format!("{} panel runs{}", panels.len(), if options.ghost { " and the reference ghost" } else { "" }),
        Some(runs.wall_s()),
        Some((steps.clone(), expected)),
    );
    let counting = AnimationOptions { cancel: options.cancel.clone().counting(steps), ..options.clone() };
    let tracks = animation::tracks(scene, panels, &counting, &Methods::builtin());
    drop(line);
    let (tracks, reference) = tracks?;
    let mut out = Vec::new();
    for (_, format) in targets {
        let bar = crate::output::progress_bar(&format!(
            "animate {} {{bar:40}} {{pos}}/{{len}} frames (est. {}), {{elapsed}} elapsed, ~{{eta}} left",
            format.extension(),
            crate::estimate::seconds(
                crate::estimate::stage_s(&e, StageKind::Frames).unwrap_or(0.0) / targets.len() as f64
            )
        ));
        let progress = |done: usize, total: usize| {
            if let Some(bar) = &bar {
                bar.set_length(total as u64);
                bar.set_position(done as u64);
            }
        };
        out.push(render(scene, &tracks, reference.as_ref(), options, *format, &progress, &Methods::builtin())?);
        if let Some(bar) = &bar {
            bar.finish_and_clear();
        }
    }
    Ok(out)
}
