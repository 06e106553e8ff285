//! Accuracy against cost: `plumesph sweep SWEEP.toml` runs variants of a scene along axes (resolution,
//! kernel, h/dx, CFL, Mach, artificial viscosity, backend) and records for each its wall time,
//! particle-steps, memory and error against a reference (docs/accuracy-cost.md).

use crate::kernel::{Kernel, KernelKind};
use crate::real::{Real, Vector, dot};
use crate::scene::{Case, override_key};
use crate::step::Stepper;
use anyhow::{Context, Result, anyhow, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// Which error a sweep measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Study {
    TaylorGreen,
    KernelInterpolation,
    Jet,
    StratifiedPlume,
}

impl Study {
    pub fn name(self) -> &'static str {
        match self {
            Study::TaylorGreen => "taylor_green",
            Study::KernelInterpolation => "kernel_interpolation",
            Study::Jet => "jet",
            Study::StratifiedPlume => "stratified_plume",
        }
    }
    fn parse(s: &str) -> Option<Study> {
        [Study::TaylorGreen, Study::KernelInterpolation, Study::Jet, Study::StratifiedPlume]
            .into_iter()
            .find(|k| k.name() == s)
    }
    /// What the error column means.
    pub fn error_meaning(self) -> &'static str {
        match self {
            Study::TaylorGreen => {
                "sum over particles and components of |u - u_exact| / the same sum of |u_exact| at the end time, u_exact the Taylor-Green field of amplitude U(t) = U exp(-2 nu k^2 t) (error2: |max|u| - U(t)| / U(t))"
            }
            Study::KernelInterpolation => {
                "max |<f> - f| of f = prod sin(2 pi x_k) on the periodic unit box (error2: max |<grad f> - grad f| / 2 pi)"
            }
            Study::Jet => "largest |M/mean - 1| of the momentum flux over the fit range (analysis Summary)",
            Study::StratifiedPlume => "|z_max / z_max(MTT) - 1| (error2: |z_max / z_max(finest) - 1|)",
        }
    }
}

/// Backend and precision of a variant.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Backend {
    CpuF64,
    CpuF32,
    Gpu,
}

impl Backend {
    pub fn name(self) -> &'static str {
        match self {
            Backend::CpuF64 => "cpu-f64",
            Backend::CpuF32 => "cpu-f32",
            Backend::Gpu => "gpu",
        }
    }
    fn parse(s: &str) -> Option<Backend> {
        [Backend::CpuF64, Backend::CpuF32, Backend::Gpu].into_iter().find(|b| b.name() == s)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    Product,
    OneAtATime,
}

/// A validated sweep file.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub path: PathBuf,
    pub name: String,
    pub scene_path: PathBuf,
    pub scene_text: String,
    pub study: Study,
    pub until: Option<f64>,
    /// kernel_interpolation: lattice perturbation as a fraction of dx.
    pub perturbation: f64,
    pub mode: Mode,
    /// Scene-key axes in file order (key, values); the backend axis apart.
    pub axes: Vec<(String, Vec<toml::Value>)>,
    pub backends: Vec<Backend>,
}

/// One point of the sweep.
#[derive(Clone, Debug)]
pub struct Variant {
    /// The axis settings, e.g. [("particles.spacing", "0.05")].
    pub settings: Vec<(String, String)>,
    pub backend: Backend,
    pub scene_text: String,
    pub key: String,
}

/// The measured result of one variant (also its file in OUT/variants/).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct Outcome {
    pub key: String,
    pub study: String,
    pub backend: String,
    pub settings: Vec<(String, String)>,
    pub dx: f64,
    pub h_over_dx: f64,
    pub particles: u64,
    pub steps: u64,
    pub particle_steps: f64,
    pub wall_seconds: f64,
    /// Solver memory estimate (CPU: Case::memory_estimate; GPU: buffer_bytes), not measured RSS.
    pub memory_bytes: u64,
    pub error: f64,
    /// A second error where the study has one (kernel: gradient; Taylor-Green: max|u|; jet and plume:
    /// relative to the finest run), else NaN.
    pub error2: f64,
    /// Empty when the variant ran; otherwise why it failed (blow-up, no GPU, ...).
    pub failure: String,
    /// What ran it: "cpu, N threads" or the GPU adapter's name; a table compares rows of one device only.
    /// Empty in variant files written before it was recorded.
    #[serde(default)]
    pub device: String,
    /// The study's `error_meaning` when it ran: a variant kept from a sweep whose error meant something
    /// else is run again rather than mixed into the table.
    #[serde(default)]
    pub error_meaning: String,
    pub scene_text: String,
}

fn fail(path: &Path, key: &str, msg: impl std::fmt::Display) -> anyhow::Error {
    if key.is_empty() { anyhow!("{}: {msg}", path.display()) } else { anyhow!("{}: `{key}` {msg}", path.display()) }
}

impl Sweep {
    pub fn load(path: &Path) -> Result<Sweep> {
        let text = crate::scene::read_case_file(path).map_err(|e| fail(path, "", e))?;
        Sweep::from_text(path, &text)
    }

    pub fn from_text(path: &Path, text: &str) -> Result<Sweep> {
        let root: toml::Table = toml::from_str(text).map_err(|e| match e.span() {
            Some(span) => anyhow!(
                "{}:{}: {}",
                path.display(),
                crate::scene::locate::line_of_offset(text, span.start),
                e.message().trim()
            ),
            None => fail(path, "", e.message().trim()),
        })?;
        for key in root.keys() {
            if !["scene", "study", "until", "perturbation", "mode", "axes", "name"].contains(&key.as_str()) {
                return Err(fail(
                    path,
                    key,
                    "is not a sweep key (scene, study, until, perturbation, mode, name, [axes])",
                ));
            }
        }
        let str_of = |key: &str| -> Result<Option<&str>> {
            match root.get(key) {
                None => Ok(None),
                Some(toml::Value::String(s)) => Ok(Some(s.as_str())),
                Some(_) => Err(fail(path, key, "must be a string")),
            }
        };
        let num_of = |key: &str| -> Result<Option<f64>> {
            match root.get(key) {
                None => Ok(None),
                Some(toml::Value::Float(f)) => Ok(Some(*f)),
                Some(toml::Value::Integer(i)) => Ok(Some(*i as f64)),
                Some(_) => Err(fail(path, key, "must be a number")),
            }
        };
        let scene_rel = str_of("scene")?.ok_or_else(|| fail(path, "scene", "is missing: name the base scene file"))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        let scene_path = dir.join(scene_rel);
        let scene_text = crate::scene::read_case_file(&scene_path)
            .map_err(|e| fail(path, "scene", format!("= {scene_rel:?}: {} {e}", scene_path.display())))?;
        let base =
            Case::from_text(&scene_path, &scene_text).map_err(|e| fail(path, "scene", format!("is not valid: {e}")))?;
        let study_name = str_of("study")?.ok_or_else(|| fail(path, "study", "is missing"))?;
        let study = Study::parse(study_name).ok_or_else(|| {
            fail(
                path,
                "study",
                format!("is {study_name:?}; give taylor_green, kernel_interpolation, jet or stratified_plume"),
            )
        })?;
        // The study's error must be measurable on the scene, or every variant would run for nothing.
        let flow = crate::analyse::FlowKind::of(&base);
        let mismatch = match study {
            Study::TaylorGreen => (base.profile != crate::scene::ProfileKind::TaylorGreen)
                .then_some("needs a Taylor-Green scene (initial.profile = \"taylor_green\")"),
            Study::Jet => (flow != Some(crate::analyse::FlowKind::Jet))
                .then_some("needs a jet scene: a [source] with buoyancy = 0"),
            Study::StratifiedPlume => (flow != Some(crate::analyse::FlowKind::StratifiedPlume)).then_some(
                "needs a stratified plume scene: a buoyant [source] and effects.buoyancy.stratification > 0",
            ),
            Study::KernelInterpolation => None,
        };
        check_variant_memory(study, &base, "increase particles.spacing in the scene")?;
        if let Some(why) = mismatch {
            return Err(fail(path, "study", format!("= {study_name:?} {why}, but the scene {scene_rel:?} is not one")));
        }
        let until = num_of("until")?;
        if let Some(u) = until {
            if !(u.is_finite() && u > 0.0) {
                return Err(fail(path, "until", format!("is {u}; give a finite time > 0")));
            }
            base.check_end_time(u, "until").map_err(|e| anyhow!("{}: {e}", path.display()))?;
        }
        let perturbation = num_of("perturbation")?.unwrap_or(0.0);
        if !(0.0..0.5).contains(&perturbation) {
            return Err(fail(path, "perturbation", format!("is {perturbation}; give 0 <= p < 0.5 (fraction of dx)")));
        }
        if perturbation > 0.0 && study != Study::KernelInterpolation {
            return Err(fail(path, "perturbation", "is used only by study = \"kernel_interpolation\""));
        }
        let mode = match str_of("mode")? {
            None | Some("product") => Mode::Product,
            Some("one_at_a_time") => Mode::OneAtATime,
            Some(m) => return Err(fail(path, "mode", format!("is {m:?}; give \"product\" or \"one_at_a_time\""))),
        };
        let name = match str_of("name")? {
            Some(n) => n.to_string(),
            None => path.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_else(|| "sweep".into()),
        };
        let axes_table = match root.get("axes") {
            Some(toml::Value::Table(t)) => t.clone(),
            Some(_) => return Err(fail(path, "axes", "must be a table of lists")),
            None => toml::Table::new(),
        };
        let mut axes = Vec::new();
        let mut backends = vec![Backend::CpuF64];
        for (key, value) in &axes_table {
            let full = format!("axes.\"{key}\"");
            let toml::Value::Array(values) = value else {
                return Err(fail(path, &full, "must be a list of values"));
            };
            if values.is_empty() {
                return Err(fail(path, &full, "is empty; give at least one value"));
            }
            // A repeated value makes the same variant twice: one run, two rows, a zero-length
            // convergence step.
            if let Some(v) = values.iter().enumerate().find_map(|(i, v)| values[..i].contains(v).then_some(v)) {
                return Err(fail(path, &full, format!("lists {v} twice; give each value once")));
            }
            if key == "backend" {
                backends = values
                    .iter()
                    .map(|v| v.as_str().and_then(Backend::parse))
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| fail(path, &full, "takes \"cpu-f64\", \"cpu-f32\" and \"gpu\""))?;
                if study == Study::KernelInterpolation && backends != [Backend::CpuF64] {
                    return Err(fail(path, &full, "kernel_interpolation has no time stepping: only \"cpu-f64\""));
                }
                continue;
            }
            // Every value must give a valid scene on its own (errors name the sweep file and axis).
            for v in values {
                let t = apply(&scene_text, key, v).map_err(|e| fail(path, &full, format!("value {v}: {e}")))?;
                // The variant's text is rewritten: its line numbers are not the scene file's.
                let variant = Case::from_text(&scene_path, &t).map_err(|mut e| {
                    e.line = None;
                    fail(path, &full, format!("value {v} makes an invalid scene: {e}"))
                })?;
                if let Some(u) = until {
                    variant
                        .check_end_time(u, "until")
                        .map_err(|e| anyhow!("{}: with {full} = {v}: {e}", path.display()))?;
                }
                check_variant_memory(study, &variant, "drop the value from the axis")
                    .map_err(|e| fail(path, &full, format!("value {v}: {e:#}")))?;
            }
            axes.push((key.clone(), values.clone()));
        }
        Ok(Sweep {
            path: path.to_path_buf(),
            name,
            scene_path,
            scene_text,
            study,
            until,
            perturbation,
            mode,
            axes,
            backends,
        })
    }

    /// The variants: the cartesian product of the axes (mode = "product"), or each axis varied alone
    /// around the first value of every other axis (mode = "one_at_a_time").
    pub fn variants(&self) -> Result<Vec<Variant>> {
        let mut combos: Vec<Vec<usize>> = vec![vec![]];
        match self.mode {
            Mode::Product => {
                for (_, vals) in &self.axes {
                    combos = combos
                        .into_iter()
                        .flat_map(|c| (0..vals.len()).map(move |i| [c.clone(), vec![i]].concat()))
                        .collect();
                }
            }
            Mode::OneAtATime => {
                combos = vec![vec![0; self.axes.len()]];
                for (a, (_, vals)) in self.axes.iter().enumerate() {
                    for i in 1..vals.len() {
                        let mut c = vec![0; self.axes.len()];
                        c[a] = i;
                        combos.push(c);
                    }
                }
            }
        }
        let mut out = Vec::new();
        for combo in combos {
            let mut text = self.scene_text.clone();
            let mut settings = Vec::new();
            for (&i, (key, vals)) in combo.iter().zip(&self.axes) {
                text = apply(&text, key, &vals[i]).map_err(|e| fail(&self.path, key, e))?;
                settings.push((key.clone(), value_text(&vals[i])));
            }
            for &b in &self.backends {
                let key = variant_key(self, b, &text);
                out.push(Variant { settings: settings.clone(), backend: b, scene_text: text.clone(), key });
            }
        }
        Ok(out)
    }
}

fn value_text(v: &toml::Value) -> String {
    match v {
        toml::Value::String(s) => s.clone(),
        other => other.to_string(),
    }
}

/// Applies one axis value to a scene text: a scene key path, or the named axis `fluid.mach` on a scene
/// that gives `sound_speed` (then c0 = U / mach with U = fluid.velocity_scale or initial.velocity).
pub fn apply(text: &str, key: &str, value: &toml::Value) -> Result<String, String> {
    if key == "fluid.mach" {
        let root: toml::Table = toml::from_str(text).map_err(|e| e.to_string())?;
        let fluid = root.get("fluid").and_then(|f| f.as_table());
        if fluid.is_some_and(|f| f.contains_key("sound_speed")) {
            let num = |v: Option<&toml::Value>| v.and_then(|v| v.as_float().or(v.as_integer().map(|i| i as f64)));
            let u = num(fluid.and_then(|f| f.get("velocity_scale")))
                .or(num(root.get("initial").and_then(|t| t.get("velocity"))))
                .ok_or("needs fluid.velocity_scale or initial.velocity in the scene to turn a Mach number into c0")?;
            let mach = num(Some(value)).ok_or("takes numbers")?;
            if !(mach > 0.0) {
                return Err(format!("is {mach}; give a Mach number > 0"));
            }
            return override_key(text, "fluid.sound_speed", toml::Value::Float(u / mach));
        }
    }
    override_key(text, key, value.clone())
}

/// FNV-1a of what decides a variant's result: its file name in OUT/variants/.
fn variant_key(sweep: &Sweep, backend: Backend, text: &str) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let id = format!("{}|{}|{:?}|{}|{}", sweep.study.name(), backend.name(), sweep.until, sweep.perturbation, text);
    for b in id.bytes() {
        h ^= b as u64;
        h = h.wrapping_mul(0x100_0000_01b3);
    }
    format!("{h:016x}")
}

#[derive(Clone, Debug)]
pub struct SweepOptions {
    pub out: PathBuf,
    pub jobs: usize,
    pub progress: bool,
    pub adapter: Option<String>,
}

/// What a sweep did.
pub struct Report {
    pub outcomes: Vec<Outcome>,
    pub ran: usize,
    pub skipped: usize,
    /// (group description, observed order, points) of error against dx.
    pub orders: Vec<(String, f64, usize)>,
    pub files: Vec<PathBuf>,
}

pub fn run(sweep: &Sweep, opts: &SweepOptions) -> Result<Report> {
    anyhow::ensure!(opts.jobs > 0, "--jobs 0: give at least 1");
    let vdir = opts.out.join("variants");
    std::fs::create_dir_all(&vdir).with_context(|| format!("cannot create {}", vdir.display()))?;
    let variants = sweep.variants()?;
    let mut results: Vec<Option<Outcome>> = vec![None; variants.len()];
    let mut todo = Vec::new();
    for (i, v) in variants.iter().enumerate() {
        let file = vdir.join(format!("{}.toml", v.key));
        let done = std::fs::read_to_string(&file).ok().and_then(|t| toml::from_str::<Outcome>(&t).ok()).filter(|o| {
            o.scene_text == v.scene_text
                && o.backend == v.backend.name()
                && o.study == sweep.study.name()
                && (o.error_meaning == sweep.study.error_meaning() || kept_from_before_meanings(o, sweep.study))
        });
        match done {
            Some(o) => results[i] = Some(o),
            None => todo.push(i),
        }
    }
    let skipped = variants.len() - todo.len();
    let bar = if opts.progress {
        let bar = indicatif::ProgressBar::new(variants.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} variants {msg} [{elapsed_precise}]")
                .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        bar.set_position(skipped as u64);
        if skipped > 0 {
            bar.println(format!("{skipped} variant(s) already done in {}, skipped", vdir.display()));
        }
        bar
    } else {
        indicatif::ProgressBar::hidden()
    };
    // The adapter is opened before any variant runs: a missing or misnamed one is the sweep's error,
    // not a failure recorded (and kept as done) for each GPU variant.
    let wants_gpu = todo.iter().any(|&i| variants[i].backend == Backend::Gpu);
    anyhow::ensure!(
        opts.adapter.is_none() || variants.iter().any(|v| v.backend == Backend::Gpu),
        "--adapter {:?} picks a GPU adapter, but {} runs no GPU variant (its backends); drop --adapter or add \"gpu\" to the sweep's backends",
        opts.adapter.as_deref().unwrap_or_default(),
        sweep.path.display()
    );
    let gpu: Mutex<Option<Arc<crate::gpu::GpuContext>>> = Mutex::new(None);
    if wants_gpu {
        gpu_context(opts, &gpu)
            .with_context(|| format!("{}: its GPU variants need an adapter", sweep.path.display()))?;
    }
    let next = AtomicUsize::new(0);
    let shared = Mutex::new(&mut results);
    let first_error: Mutex<Option<anyhow::Error>> = Mutex::new(None);
    std::thread::scope(|s| {
        for _ in 0..opts.jobs.min(todo.len()).max(1) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&i) = todo.get(k) else { break };
                    let v = &variants[i];
                    let label: Vec<String> = v.settings.iter().map(|(k, x)| format!("{k}={x}")).collect();
                    bar.set_message(format!("{} {}", v.backend.name(), label.join(" ")));
                    let outcome = measure(sweep, v, opts, &gpu);
                    let outcome = match outcome {
                        Ok(o) => o,
                        Err(e) => {
                            first_error.lock().unwrap().get_or_insert(e);
                            break;
                        }
                    };
                    let file = vdir.join(format!("{}.toml", v.key));
                    let saved = toml::to_string(&outcome)
                        .map_err(anyhow::Error::from)
                        .and_then(|t| crate::output::snapshot::write_atomic(&file, |tmp| Ok(std::fs::write(tmp, &t)?)));
                    if let Err(e) = saved {
                        first_error.lock().unwrap().get_or_insert(e);
                        break;
                    }
                    bar.println(format!(
                        "{} {}: error {:.3e}, {:.2} s{}",
                        v.backend.name(),
                        label.join(" "),
                        outcome.error,
                        outcome.wall_seconds,
                        if outcome.failure.is_empty() { String::new() } else { format!(" ({})", outcome.failure) }
                    ));
                    shared.lock().unwrap()[i] = Some(outcome);
                    bar.inc(1);
                }
            });
        }
    });
    bar.finish_and_clear();
    if let Some(e) = first_error.into_inner().unwrap() {
        return Err(e);
    }
    let mut outcomes: Vec<Outcome> = results.into_iter().flatten().collect();
    if matches!(sweep.study, Study::Jet | Study::StratifiedPlume) {
        relative_to_finest(sweep.study, &mut outcomes);
    }
    let orders = convergence_orders(&outcomes);
    let files = write_outputs(sweep, &opts.out, &outcomes, &orders)?;
    Ok(Report { outcomes, ran: todo.len(), skipped, orders, files })
}

/// Variant files written before the error definition was stored hold none; of the studies only
/// Taylor-Green's error has changed since (from max|u| to L1), so the others' results still hold.
fn kept_from_before_meanings(o: &Outcome, study: Study) -> bool {
    o.error_meaning.is_empty() && study != Study::TaylorGreen
}

/// Measures one variant. A variant that blows up or cannot run is an outcome with `failure` set, not
/// an error of the sweep.
fn measure(
    sweep: &Sweep,
    v: &Variant,
    opts: &SweepOptions,
    gpu: &Mutex<Option<Arc<crate::gpu::GpuContext>>>,
) -> Result<Outcome> {
    let case = Case::from_text(&sweep.scene_path, &v.scene_text).map_err(|e| anyhow!("{e}"))?;
    let mut o = Outcome {
        key: v.key.clone(),
        study: sweep.study.name().into(),
        backend: v.backend.name().into(),
        settings: v.settings.clone(),
        dx: case.dx,
        h_over_dx: case.h / case.dx,
        particles: case.particle_count() as u64,
        steps: 0,
        particle_steps: 0.0,
        wall_seconds: 0.0,
        memory_bytes: 0,
        error: f64::NAN,
        error2: f64::NAN,
        failure: String::new(),
        device: match v.backend {
            Backend::Gpu => String::new(), // named once the adapter is open
            _ => format!("cpu, {} threads", rayon::current_num_threads()),
        },
        error_meaning: sweep.study.error_meaning().into(),
        scene_text: v.scene_text.clone(),
    };
    let result = match sweep.study {
        Study::KernelInterpolation => {
            kernel_study(&case, sweep.perturbation, &mut o);
            Ok(())
        }
        Study::TaylorGreen => taylor_green_study(sweep, &case, v.backend, opts, gpu, &mut o),
        Study::Jet | Study::StratifiedPlume => free_shear_study(sweep, &case, v, opts, gpu, &mut o),
    };
    if let Err(e) = result {
        o.failure = format!("{e:#}").replace('\n', " ");
    }
    Ok(o)
}

/// Interpolation of f = prod sin(2 pi x_k) and of its gradient on the periodic unit box, n = round(1/dx)
/// per axis, no time stepping.
/// Refuses a variant that cannot fit in memory, before the sweep starts: a solver in f64 (the most any
/// backend holds on the host), or the kernel study's lattice and sums (`kernel_memory`).
fn check_variant_memory(study: Study, case: &Case, fix: &str) -> Result<()> {
    if study != Study::KernelInterpolation {
        return crate::run::ensure_memory(case, 8, fix);
    }
    let n = kernel_lattice_side(case).pow(case.dimension as u32);
    crate::run::ensure_fits(
        kernel_memory(n, case.dimension),
        &format!("{}: the kernel study needs about {{}} ({n} particles)", case.path.display()),
        fix,
    )
}

/// Particles per side of the kernel study's periodic unit box.
fn kernel_lattice_side(case: &Case) -> usize {
    ((case.hi[0] - case.lo[0]) / case.dx).round().max(2.0) as usize
}

/// Positions, value and gradient per particle plus the cell lists.
fn kernel_memory(count: usize, dimension: usize) -> usize {
    count * 8 * (2 * dimension + 1) + count * 8
}

fn kernel_study(case: &Case, perturbation: f64, o: &mut Outcome) {
    let n = kernel_lattice_side(case);
    let start = Instant::now();
    let (e, g, count) = match case.dimension {
        2 => interpolation_errors::<2>(case.kernel, n, case.h / case.dx, perturbation, case.seed),
        _ => interpolation_errors::<3>(case.kernel, n, case.h / case.dx, perturbation, case.seed),
    };
    o.wall_seconds = start.elapsed().as_secs_f64();
    o.dx = 1.0 / n as f64;
    o.particles = count as u64;
    o.memory_bytes = kernel_memory(count, case.dimension) as u64;
    o.error = e;
    o.error2 = g;
}

/// Largest error of the SPH interpolation sum_j V f_j W_ij and of the gradient sum_j V f_j grad_i W_ij
/// (the latter over 2 pi, the largest |grad f| component) of f = prod sin(2 pi x_k); and the particle count.
pub fn interpolation_errors<const D: usize>(
    kind: KernelKind,
    n: usize,
    h_over_dx: f64,
    perturbation: f64,
    seed: u64,
) -> (f64, f64, usize) {
    use std::f64::consts::PI;
    let lat = crate::commands::verify::PeriodicLattice::<D>::new(n, perturbation, seed);
    let kernel = Kernel::<f64>::new(kind, h_over_dx * lat.dx, D);
    let k = 2.0 * PI;
    let field = |x: &Vector<f64, D>| x.iter().map(|c| (k * c).sin()).product::<f64>();
    let grad = |x: &Vector<f64, D>| -> Vector<f64, D> {
        std::array::from_fn(|a| {
            (0..D).map(|b| if a == b { k * (k * x[b]).cos() } else { (k * x[b]).sin() }).product::<f64>()
        })
    };
    let volume = lat.dx.powi(D as i32);
    let mut value = vec![0.0; lat.pos.len()];
    let mut gradient = vec![[0.0; D]; lat.pos.len()];
    lat.for_each_pair(&kernel, |i, j, r| {
        let rr = dot(&r, &r).sqrt();
        let fj = field(&lat.pos[j]);
        value[i] += volume * fj * kernel.value(rr);
        let gf = kernel.gradient_factor(rr);
        for a in 0..D {
            gradient[i][a] += volume * fj * gf * r[a];
        }
    });
    let e = lat.pos.iter().zip(&value).map(|(x, v)| (v - field(x)).abs()).fold(0.0, f64::max);
    let g = lat
        .pos
        .iter()
        .zip(&gradient)
        .flat_map(|(x, gv)| {
            let exact = grad(x);
            (0..D).map(move |a| (gv[a] - exact[a]).abs())
        })
        .fold(0.0, f64::max)
        / k;
    (e, g, lat.pos.len())
}

/// Advances a stepper to time t, shortening the last step to land on it.
fn advance_to(s: &mut impl Stepper, t: f64) -> Result<()> {
    if let Err(b) = crate::step::advance_to(s, t)? {
        bail!("blew up at step {} (t = {:.4e}): {b}", s.step(), s.time());
    }
    Ok(())
}

/// (L1 error of the velocity field, max|u| error) of a Taylor-Green snapshot: `verify::taylor_green_state_errors`.
fn tg_errors(case: &Case, snap: &crate::output::Snapshot, t: f64) -> (f64, f64) {
    let field = |name: &str| snap.fields.iter().find(|f| f.name == name).expect("snapshots hold position and velocity");
    let (pos, vel) = (field("position"), field("velocity"));
    let states =
        pos.data.chunks(pos.components).zip(vel.data.chunks(vel.components)).map(|(x, u)| ([x[0], x[1]], [u[0], u[1]]));
    let (max_u, l1) = crate::commands::verify::taylor_green_state_errors(case, states, t);
    (l1, max_u)
}

fn gpu_context(
    opts: &SweepOptions,
    gpu: &Mutex<Option<Arc<crate::gpu::GpuContext>>>,
) -> Result<Arc<crate::gpu::GpuContext>> {
    let mut g = gpu.lock().unwrap();
    if g.is_none() {
        *g = Some(Arc::new(crate::gpu::GpuContext::new(opts.adapter.as_deref())?));
    }
    Ok(g.clone().unwrap())
}

fn taylor_green_study(
    sweep: &Sweep,
    case: &Case,
    backend: Backend,
    opts: &SweepOptions,
    gpu: &Mutex<Option<Arc<crate::gpu::GpuContext>>>,
    o: &mut Outcome,
) -> Result<()> {
    anyhow::ensure!(case.dimension == 2, "the taylor_green study needs a 2-D Taylor-Green scene");
    let t = sweep.until.unwrap_or(case.t_end);
    fn cpu<T: Real>(case: &Case, t: f64, o: &mut Outcome) -> Result<crate::output::Snapshot> {
        let mut s = crate::run::make_solver::<T, 2>(case, None)?;
        o.memory_bytes = crate::step::resources::cpu_memory(case, std::mem::size_of::<T>()) as u64;
        let start = Instant::now();
        advance_to(&mut s, t)?;
        o.wall_seconds = start.elapsed().as_secs_f64();
        o.steps = s.step;
        o.particles = s.len() as u64;
        Ok(crate::cpu::Solver::snapshot(&s))
    }
    let snap = match backend {
        Backend::CpuF64 => cpu::<f64>(case, t, o)?,
        Backend::CpuF32 => cpu::<f32>(case, t, o)?,
        Backend::Gpu => {
            let ctx = gpu_context(opts, gpu)?;
            o.device = ctx.info.name.clone();
            let state = crate::run::make_state::<f32, 2>(case, None)?;
            let mut g = crate::gpu::solver::GpuSolver::<2>::from_state(&ctx, case, state, t)?;
            o.memory_bytes = g.buffer_bytes();
            let start = Instant::now();
            advance_to(&mut g, t)?;
            let snap = g.snapshot()?; // reads back: the device has finished
            o.wall_seconds = start.elapsed().as_secs_f64();
            o.steps = g.step;
            o.particles = g.len() as u64;
            snap
        }
    };
    o.particle_steps = o.particles as f64 * o.steps as f64;
    (o.error, o.error2) = tg_errors(case, &snap, t);
    Ok(())
}

/// Runs a jet or stratified plume variant with snapshots (in OUT/variants/<key>/) and analyses it.
fn free_shear_study(
    sweep: &Sweep,
    case: &Case,
    v: &Variant,
    opts: &SweepOptions,
    gpu: &Mutex<Option<Arc<crate::gpu::GpuContext>>>,
    o: &mut Outcome,
) -> Result<()> {
    let dir = opts.out.join("variants").join(&v.key);
    let _ = std::fs::remove_dir_all(&dir);
    let mut ro = crate::run::RunOptions::new(&dir);
    ro.until = sweep.until;
    match v.backend {
        Backend::CpuF64 => ro.precision = crate::run::Precision::F64,
        Backend::CpuF32 => ro.precision = crate::run::Precision::F32,
        Backend::Gpu => {
            ro.precision = crate::run::Precision::F32;
            let ctx = gpu_context(opts, gpu)?;
            o.device = ctx.info.name.clone();
            ro.gpu = Some(ctx);
        }
    }
    ro.precision_default = false;
    o.memory_bytes = match v.backend {
        Backend::CpuF64 => crate::step::resources::cpu_memory(case, 8),
        _ => crate::step::resources::cpu_memory(case, 4),
    } as u64;
    let summary = crate::run::run(case, &ro)?;
    o.wall_seconds = summary.wall_seconds;
    o.steps = summary.steps;
    o.particles = summary.particles as u64;
    o.particle_steps = summary.particles as f64 * summary.steps as f64;
    let a = crate::analyse::analyse(&dir, &crate::analyse::AnalyseOptions { plots: false, ..Default::default() })?;
    o.error = match sweep.study {
        Study::Jet => a.m_deviation,
        _ => (a.z_max / a.z_max_theory - 1.0).abs(),
    };
    // Keep z_max for the finest-run comparison.
    o.error2 = if sweep.study == Study::StratifiedPlume { a.z_max } else { a.m_mean };
    Ok(())
}

/// Jet: error2 = |M_mean / M_mean(finest) - 1|; stratified: |z_max / z_max(finest) - 1|; finest = the
/// smallest dx among the runs that did not fail (the first such).
fn relative_to_finest(_study: Study, outcomes: &mut [Outcome]) {
    let finest = outcomes
        .iter()
        .filter(|o| o.failure.is_empty() && o.error2.is_finite())
        .min_by(|a, b| a.dx.total_cmp(&b.dx))
        .map(|o| o.error2);
    for o in outcomes.iter_mut() {
        o.error2 = match finest {
            Some(r) if o.error2.is_finite() && r != 0.0 => (o.error2 / r - 1.0).abs(),
            _ => f64::NAN,
        };
    }
}

/// Least-squares slope of log error against log dx.
pub fn slope(points: &[(f64, f64)]) -> f64 {
    let pts: Vec<(f64, f64)> =
        points.iter().filter(|p| p.0 > 0.0 && p.1 > 0.0 && p.1.is_finite()).map(|p| (p.0.ln(), p.1.ln())).collect();
    let n = pts.len() as f64;
    let (mx, my) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

/// The observed order of each group of variants that differ only in resolution (particles.spacing).
fn convergence_orders(outcomes: &[Outcome]) -> Vec<(String, f64, usize)> {
    let mut groups: Vec<(String, Vec<(f64, f64)>)> = Vec::new();
    for o in outcomes.iter().filter(|o| o.failure.is_empty()) {
        let others: Vec<String> =
            o.settings.iter().filter(|(k, _)| k != "particles.spacing").map(|(k, v)| format!("{k}={v}")).collect();
        let label = format!("{} {}", o.backend, others.join(" ")).trim().to_string();
        match groups.iter_mut().find(|g| g.0 == label) {
            Some(g) => g.1.push((o.dx, o.error)),
            None => groups.push((label, vec![(o.dx, o.error)])),
        }
    }
    groups
        .into_iter()
        .filter_map(|(label, pts)| {
            let mut dxs: Vec<f64> = pts.iter().map(|p| p.0).collect();
            dxs.sort_by(f64::total_cmp);
            dxs.dedup();
            (dxs.len() >= 2).then(|| (label, slope(&pts), pts.len()))
        })
        .collect()
}

/// Indices of the Pareto-optimal outcomes: no other has both less wall time and less error.
pub fn pareto(points: &[(f64, f64)]) -> Vec<usize> {
    (0..points.len())
        .filter(|&i| {
            let (t, e) = points[i];
            e.is_finite()
                && !points.iter().enumerate().any(|(j, &(tj, ej))| j != i && tj <= t && ej <= e && (tj < t || ej < e))
        })
        .collect()
}

pub const CSV_HEADER: &str = "study,backend,device,settings,dx,h_over_dx,particles,steps,particle_steps,wall_s,memory_bytes,error,error2,pareto,failure";

fn write_outputs(
    sweep: &Sweep,
    out: &Path,
    outcomes: &[Outcome],
    orders: &[(String, f64, usize)],
) -> Result<Vec<PathBuf>> {
    let points: Vec<(f64, f64)> = outcomes
        .iter()
        .map(|o| if o.failure.is_empty() { (o.wall_seconds.max(1e-6), o.error) } else { (f64::NAN, f64::NAN) })
        .collect();
    let front = pareto(&points);
    let settings = |o: &Outcome| o.settings.iter().map(|(k, v)| format!("{k}={v}")).collect::<Vec<_>>().join(" ");
    let mut csv = format!("{CSV_HEADER}\n");
    let mut md = format!(
        "# Sweep {} ({}, base scene {})\n\nerror: {}\n\n| backend | device | settings | dx | h/dx | particles | steps | particle-steps | wall s | memory MB | error | error2 | Pareto |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        sweep.name,
        sweep.study.name(),
        sweep.scene_path.display(),
        sweep.study.error_meaning()
    );
    for (i, o) in outcomes.iter().enumerate() {
        let on = front.contains(&i);
        writeln!(
            csv,
            "{},{},{},{},{:.6e},{:.4},{},{},{:.6e},{:.4},{},{:.6e},{:.6e},{},{}",
            o.study,
            o.backend,
            o.device.replace(',', ";"),
            settings(o),
            o.dx,
            o.h_over_dx,
            o.particles,
            o.steps,
            o.particle_steps,
            o.wall_seconds,
            o.memory_bytes,
            o.error,
            o.error2,
            on,
            o.failure.replace(',', ";")
        )?;
        writeln!(
            md,
            "| {} | {} | {} | {:.4} | {:.2} | {} | {} | {:.3e} | {:.3} | {:.2} | {} | {} | {} |",
            o.backend,
            if o.device.is_empty() { "-" } else { &o.device },
            settings(o),
            o.dx,
            o.h_over_dx,
            o.particles,
            o.steps,
            o.particle_steps,
            o.wall_seconds,
            o.memory_bytes as f64 / 1e6,
            if o.failure.is_empty() { format!("{:.3e}", o.error) } else { format!("failed: {}", o.failure) },
            if o.error2.is_finite() { format!("{:.3e}", o.error2) } else { "-".into() },
            if on { "yes" } else { "" }
        )?;
    }
    let mut orders_text = String::new();
    for (label, p, n) in orders {
        writeln!(orders_text, "observed order with resolution ({label}, {n} runs): {p:.2}")?;
    }
    if orders.is_empty() {
        orders_text.push_str("observed order with resolution: no group with two or more spacings\n");
    }
    md.push_str("\nObserved order (least-squares slope of log error against log dx, per group of variants that differ only in spacing):\n\n");
    for line in orders_text.lines() {
        writeln!(md, "- {line}")?;
    }
    let files = vec![out.join("results.csv"), out.join("results.md"), out.join("convergence.txt")];
    // Written whole or not at all: a crash keeps the previous table.
    let atomic =
        |path: &Path, text: &str| crate::output::snapshot::write_atomic(path, |tmp| Ok(std::fs::write(tmp, text)?));
    atomic(&files[0], &csv)?;
    atomic(&files[1], &md)?;
    atomic(&files[2], &orders_text)?;
    let mut files = files;
    let png = out.join(format!("{}.png", sweep.study.name()));
    plot(&png, sweep, outcomes, &points, &front)?;
    files.push(png);
    Ok(files)
}

fn plot(path: &Path, sweep: &Sweep, outcomes: &[Outcome], points: &[(f64, f64)], front: &[usize]) -> Result<()> {
    // Drawn beside the file and renamed onto it: a failure never leaves half a picture.
    crate::output::snapshot::write_atomic(path, |tmp| {
        use plotters::prelude::*;
        crate::analyse::register_plot_font()?;
        let err = |e: &dyn std::fmt::Display| anyhow!("cannot draw {}: {e}", path.display());
        let ok: Vec<(f64, f64)> =
            points.iter().copied().filter(|p| p.0.is_finite() && p.1 > 0.0 && p.1.is_finite()).collect();
        let (mut t0, mut t1, mut e0, mut e1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for &(t, e) in &ok {
            (t0, t1, e0, e1) = (t0.min(t), t1.max(t), e0.min(e), e1.max(e));
        }
        if ok.is_empty() {
            (t0, t1, e0, e1) = (1e-3, 1.0, 1e-3, 1.0);
        }
        let (t0, t1, e0, e1) = (t0 / 1.5, t1 * 1.5, e0 / 1.5, e1 * 1.5);
        let root = BitMapBackend::new(tmp, (900, 640)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| err(&e))?;
        let font = crate::analyse::PLOT_FONT;
        let mut chart = ChartBuilder::on(&root)
            .caption(format!("{}: error against wall time", sweep.name), (font, 24))
            .margin(16)
            .x_label_area_size(50)
            .y_label_area_size(80)
            .build_cartesian_2d((t0..t1).log_scale(), (e0..e1).log_scale())
            .map_err(|e| err(&e))?;
        chart
            .configure_mesh()
            .x_desc("wall time [s]")
            .y_desc("error")
            // Log-axis ticks are sums of floats (0.30000000000000004): print them as a reader would.
            .x_label_formatter(&|v| crate::output::significant(*v, 3))
            .y_label_formatter(&|v| crate::output::significant(*v, 3))
            .label_style((font, 15))
            .axis_desc_style((font, 17))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| err(&e))?;
        let colours = [RGBColor(31, 119, 180), RGBColor(214, 39, 40), RGBColor(44, 160, 44), RGBColor(148, 103, 189)];
        // Each backend once, in order of first appearance (variants interleave them).
        let mut backends: Vec<&str> = Vec::new();
        for o in outcomes {
            if !backends.contains(&o.backend.as_str()) {
                backends.push(&o.backend);
            }
        }
        for (bi, b) in backends.iter().enumerate() {
            let colour = colours[bi % colours.len()];
            let pts: Vec<(f64, f64)> = outcomes
                .iter()
                .zip(points)
                .filter(|(o, p)| o.backend == *b && p.0.is_finite() && p.1 > 0.0 && p.1.is_finite())
                .map(|(_, p)| *p)
                .collect();
            chart
                .draw_series(pts.iter().map(|&p| Circle::new(p, 5, colour.filled())))
                .map_err(|e| err(&e))?
                .label(b.to_string())
                .legend(move |(x, y)| Circle::new((x + 10, y), 5, colour.filled()));
        }
        let mut fp: Vec<(f64, f64)> = front.iter().map(|&i| points[i]).filter(|p| p.1 > 0.0).collect();
        fp.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(fp.clone(), BLACK.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label("Pareto front")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], BLACK.stroke_width(2)));
        chart.draw_series(fp.iter().map(|&p| Circle::new(p, 8, BLACK.stroke_width(2)))).map_err(|e| err(&e))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font((font, 15))
            .draw()
            .map_err(|e| err(&e))?;
        root.present().map_err(|e| err(&e))?;
        Ok(())
    })
}
