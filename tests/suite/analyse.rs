//! `plumesph analyse` on synthetic runs: snapshots built here, with particles on a lattice carrying an
//! analytic similarity profile whose fluxes, widths and alpha are known, must give those back within
//! the lattice's sampling error; and a bad run directory must give an error that names the fix.
//!
//! Why the tolerances hold: the lattice puts particles at half-integer multiples of dx from the axis,
//! so each radial bin of width dx holds one lattice column (per side) at its centre. The fluxes are
//! then the midpoint rule for a Gaussian resolved by 8 dx or more, exact to far below 0.1 %; the bands
//! (2 dx) average two rows symmetric about their centre. The centreline bin samples w at dx/2 (2-D) or
//! dx/sqrt(2) (3-D) from the axis, exp(-(dx/2 b_g)^2) below w_c: 0.4 % (2-D), up to 2 % (3-D) at the
//! narrowest band used. The half-width is interpolated linearly between bin centres (error about
//! 1e-3 b). The alpha fit integrates exact profiles with the trapezoidal rule.

use plumesph::analyse::{AnalyseOptions, FlowKind, Summary, analyse};
use plumesph::output::snapshot::write_snapshot;
use plumesph::output::{Field, Snapshot};
use plumesph::scene::{Case, override_key};
use std::path::{Path, PathBuf};

fn case_text(name: &str, overrides: &[(&str, toml::Value)]) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("cases").join(name);
    let mut text = std::fs::read_to_string(&path).unwrap();
    for (key, value) in overrides {
        text = override_key(&text, key, value.clone()).unwrap();
    }
    Case::from_text(&path, &text).unwrap_or_else(|e| panic!("{e}"));
    text
}

fn test_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("plumesph-analyse-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// One particle of a synthetic snapshot: position, velocity, buoyancy, tracer, kind.
#[derive(Clone)]
struct P {
    x: Vec<f64>,
    u: Vec<f64>,
    b: f64,
    c: f64,
    kind: u8,
}

/// A synthetic snapshot at rest pressure: the scene's reference gravity's hydrostatic pressure, so that
/// the head p/rho + g z is the same everywhere.
fn write(dir: &Path, step: u64, time: f64, scene: &str, dx: f64, particles: &[P]) {
    let rest = hydrostatic(scene);
    let pressure: Vec<f64> = particles.iter().map(|p| rest(p.x[p.x.len() - 1])).collect();
    write_with_pressure(dir, step, time, scene, dx, particles, &pressure);
}

/// The reference gravity's hydrostatic pressure at height z, up to a constant (density 1).
fn hydrostatic(scene: &str) -> impl Fn(f64) -> f64 {
    let case = Case::from_text(Path::new("synthetic.toml"), scene).unwrap();
    let g = case.effects.body_force.as_ref().map_or(0.0, |g| g[case.dimension - 1]);
    move |z| g * z
}

fn write_with_pressure(dir: &Path, step: u64, time: f64, scene: &str, dx: f64, particles: &[P], pressure: &[f64]) {
    let snap = synthetic_snapshot(step, time, scene, dx, particles, pressure);
    write_snapshot(&dir.join(format!("snap_{step:08}.h5")), &snap).unwrap();
}

/// The fields the analysis reads (at density 1, mass dx^d): a snapshot `analyse` takes but a restart
/// does not (no rates, no counters).
fn synthetic_snapshot(step: u64, time: f64, scene: &str, dx: f64, particles: &[P], pressure: &[f64]) -> Snapshot {
    let d = particles[0].x.len();
    let n = particles.len();
    let flat = |f: &dyn Fn(&P) -> Vec<f64>| particles.iter().flat_map(f).collect::<Vec<f64>>();
    let field = |name: &str, components: usize, data: Vec<f64>| Field { name: name.into(), components, data };
    Snapshot {
        dimension: d,
        time,
        step,
        scene: scene.to_string(),
        scene_file: "jet_2d.toml".into(),
        fields: vec![
            field("position", d, flat(&|p| p.x.clone())),
            field("velocity", d, flat(&|p| p.u.clone())),
            field("density", 1, vec![1.0; n]),
            field("pressure", 1, pressure.to_vec()),
            field("mass", 1, vec![dx.powi(d as i32); n]),
            field("buoyancy", 1, flat(&|p| vec![p.b])),
            field("tracer", 1, flat(&|p| vec![p.c])),
        ],
        kind: particles.iter().map(|p| p.kind).collect(),
        id: (0..n as u64).collect(),
        counters: Vec::new(),
        cell_starts: Vec::new(),
    }
}

/// A 2-D lattice over [0, width] x [0, height] at spacing dx, sites at half-integer multiples, with a
/// base row below (kind 1) and an inflow row (kind 2) moving fast, which the analysis must ignore.
fn lattice_2d(width: f64, height: f64, dx: f64, profile: impl Fn(f64, f64) -> (f64, f64, f64)) -> Vec<P> {
    let (nx, nz) = ((width / dx).round() as usize, (height / dx).round() as usize);
    let mut out = Vec::with_capacity(nx * (nz + 1));
    for i in 0..nx {
        let x = (i as f64 + 0.5) * dx;
        out.push(P { x: vec![x, -0.5 * dx], u: vec![0.0, 100.0], b: 9.0, c: 1.0, kind: 2 });
        out.push(P { x: vec![x, -1.5 * dx], u: vec![0.0, 0.0], b: 0.0, c: 0.0, kind: 1 });
        for j in 0..nz {
            let z = (j as f64 + 0.5) * dx;
            let (w, b, c) = profile(x, z);
            out.push(P { x: vec![x, z], u: vec![0.0, w], b, c, kind: 0 });
        }
    }
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a / b - 1.0).abs()
}

/// Reads profiles.csv back: (column names, rows).
fn read_profiles(dir: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(dir.join("profiles.csv")).unwrap();
    let mut lines = text.lines();
    let head = lines.next().unwrap().split(',').map(String::from).collect();
    let rows = lines.map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect()).collect();
    (head, rows)
}

/// The synthetic 2-D flows fill a unit-wide box of the given height with the source at x = 0.5, whatever
/// box the shipped scene has; dx the spacing.
fn old_box(dx: f64, height: f64) -> Vec<(&'static str, toml::Value)> {
    let floats = |v: &[f64]| toml::Value::Array(v.iter().map(|&x| toml::Value::Float(x)).collect());
    vec![
        ("particles.spacing", toml::Value::Float(dx)),
        ("domain.max", floats(&[1.0, height])),
        ("source.centre", floats(&[0.5])),
    ]
}

fn column(head: &[String], name: &str) -> usize {
    head.iter().position(|h| h == name).unwrap()
}

#[test]
fn planar_gaussian_jet_gives_back_its_fluxes_widths_and_alpha() {
    // MTT planar jet (REFERENCE.md): M = M0, Q = 2 (alpha M z)^(1/2), top-hat width Q^2/M = 4 alpha z.
    // A Gaussian w = w_c exp(-x^2/b_g^2) has Q = pi^(1/2) w_c b_g, M = (pi/2)^(1/2) w_c^2 b_g, so
    // Q^2/M = (2 pi)^(1/2) b_g, and b_1/2 = (ln 2)^(1/2) b_g. Outside 3 b_g a weak return flow.
    let dx = 0.005;
    let scene = case_text("jet_2d_quick.toml", &old_box(dx, 1.5));
    let (alpha, m0, xc) = (0.1, 0.05, 0.5);
    let pi = std::f64::consts::PI;
    let b_g = |z: f64| 4.0 * alpha * z / (2.0 * pi).sqrt();
    let q = |z: f64| 2.0 * (alpha * m0 * z).sqrt();
    let w_c = |z: f64| q(z) / (pi.sqrt() * b_g(z));
    let jet = |x: f64, z: f64| {
        let r = (x - xc).abs();
        let w = if r < 3.0 * b_g(z) { w_c(z) * (-(r / b_g(z)).powi(2)).exp() } else { -0.01 };
        (w, 0.0, if w > 0.0 { 1.0 } else { 0.0 })
    };
    let dir = test_dir("jet2d");
    // t = 0 at rest lies outside the default window (t >= 2/2): it would dilute every flux by a third.
    write(&dir, 0, 0.0, &scene, dx, &lattice_2d(1.0, 1.5, dx, |_, _| (0.0, 0.0, 0.0)));
    let steady = lattice_2d(1.0, 1.5, dx, jet);
    write(&dir, 100, 1.0, &scene, dx, &steady);
    write(&dir, 200, 2.0, &scene, dx, &steady);

    let s: Summary = analyse(&dir, &AnalyseOptions::default()).unwrap();
    assert_eq!(s.kind, FlowKind::Jet);
    assert_eq!(s.window_snapshots, 2);
    // Default fit range: 5 W = 0.25 to 0.8 x the height below the outlet's 4 layers.
    let top = 0.8 * (1.5 - 4.0 * dx);
    assert!(rel(s.fit_range.0, 0.25) < 1e-12 && rel(s.fit_range.1, top) < 1e-12, "{:?}", s.fit_range);
    assert!(s.fit_points >= 30, "{} bands in the fit range", s.fit_points);
    assert!(rel(s.alpha, alpha) < 0.01, "alpha {}", s.alpha);
    assert!(rel(s.alpha_gauss, alpha) < 0.02, "Gaussian alpha {}", s.alpha_gauss);
    assert!(rel(s.m_mean, m0) < 0.005, "M {}", s.m_mean);
    assert!(s.m_deviation < 0.005, "M varies by {}", s.m_deviation);
    assert!((s.exponent_q - 0.5).abs() < 0.01, "Q ~ z^{}", s.exponent_q);
    assert!((s.exponent_wc + 0.5).abs() < 0.02, "w_c ~ z^{}", s.exponent_wc);
    let half = 4.0 * alpha * (std::f64::consts::LN_2 / (2.0 * pi)).sqrt();
    assert!(rel(s.spreading_half, half) < 0.015, "db_1/2/dz {} against {half}", s.spreading_half);
    assert!(rel(s.spreading_top_hat, 4.0 * alpha) < 0.01, "db/dz {}", s.spreading_top_hat);
    assert!(s.virtual_origin.abs() < 0.02, "virtual origin {}", s.virtual_origin);
    // A jet that does not sway: centred on itself it is the same jet.
    assert!(s.sway_over_b_half < 1e-9, "sway {} of b_1/2", s.sway_over_b_half);
    assert!(rel(s.spreading_half_centred, s.spreading_half) < 1e-9, "centred db_1/2/dz {}", s.spreading_half_centred);

    // Band by band over the fit range.
    let out = dir.join("analysis");
    let (head, rows) = read_profiles(&out);
    let (iz, iq, im, iw, ib) =
        (column(&head, "z"), column(&head, "Q"), column(&head, "M"), column(&head, "w_c"), column(&head, "b_half"));
    let ic = column(&head, "C");
    for r in rows.iter().filter(|r| r[iz] >= 0.25 && r[iz] <= 1.2) {
        let z = r[iz];
        assert!(rel(r[iq], q(z)) < 0.005, "Q({z}) = {} against {}", r[iq], q(z));
        assert!(rel(r[im], m0) < 0.005, "M({z}) = {}", r[im]);
        // The tracer is 1 where w > 0: its flux is Q.
        assert!(rel(r[ic], r[iq]) < 1e-9, "C({z}) = {} against Q = {}", r[ic], r[iq]);
        assert!(rel(r[iw], w_c(z)) < 0.005, "w_c({z}) = {} against {}", r[iw], w_c(z));
        let bh = b_g(z) * std::f64::consts::LN_2.sqrt();
        assert!(rel(r[ib], bh) < 0.01, "b_1/2({z}) = {} against {bh}", r[ib]);
        // The Gaussian definition: b_1/2 within 1 %, so Q_g within 1.5 %.
        let iqg = column(&head, "Q_gauss");
        assert!(rel(r[iqg], q(z)) < 0.015, "Q_gauss({z}) = {} against {}", r[iqg], q(z));
    }
    // The radial profiles: on the lattice the bin on the axis of band j holds w at dx/2 from it.
    let text = std::fs::read_to_string(out.join("radial.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("z,r,w,w_centred"));
    let row: Vec<f64> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap_or(f64::NAN)).collect::<Vec<f64>>())
        .find(|r| (r[0] - 0.5).abs() < 1.5 * dx && r[1] < dx)
        .unwrap();
    let on_axis = w_c(row[0]) * (-(0.5 * dx / b_g(row[0])).powi(2)).exp();
    assert!(rel(row[2], on_axis) < 0.005 && row[3] == row[2], "radial w at z = {}: {:?}", row[0], row);
    for f in [
        "summary.csv",
        "timeseries.csv",
        "analysis.h5",
        "profile_Q.png",
        "profile_M.png",
        "profile_b.png",
        "profile_similarity.png",
    ] {
        assert!(out.join(f).is_file(), "no {f}");
    }
    assert!(!out.join("profile_F.png").exists(), "a jet has no buoyancy flux plot");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_swaying_jet_is_told_apart_from_a_wider_one() {
    // The planar Gaussian jet of the test above, its centre at +a in one snapshot and -a in the next
    // (a = 4 dx, sites stay on the lattice). The mean profile is the mixture of the two, wider than
    // the jet; averaged about each snapshot's centre it is the jet again, and the sway is a.
    // A box 2 wide, so that no swayed Gaussian reaches across the periodic seam (the unit box's would
    // above z = 1).
    let dx = 0.005;
    let mut overrides = old_box(dx, 1.5);
    overrides[1].1 = toml::Value::Array(vec![toml::Value::Float(2.0), toml::Value::Float(1.5)]);
    overrides[2].1 = toml::Value::Array(vec![toml::Value::Float(1.0)]);
    let scene = case_text("jet_2d_quick.toml", &overrides);
    let (alpha, m0, xc, a) = (0.1, 0.05, 1.0, 4.0 * dx);
    let pi = std::f64::consts::PI;
    let b_g = |z: f64| 4.0 * alpha * z / (2.0 * pi).sqrt();
    let w_c = |z: f64| 2.0 * (alpha * m0 * z).sqrt() / (pi.sqrt() * b_g(z));
    let gauss = |x: f64, z: f64| {
        let r = x.abs();
        if r < 3.0 * b_g(z) { w_c(z) * (-(r / b_g(z)).powi(2)).exp() } else { 0.0 }
    };
    let dir = test_dir("sway");
    write(&dir, 0, 0.0, &scene, dx, &lattice_2d(2.0, 1.5, dx, |_, _| (0.0, 0.0, 0.0)));
    for (step, shift) in [(100, a), (200, -a)] {
        let jet = lattice_2d(2.0, 1.5, dx, |x, z| (gauss(x - xc - shift, z), 0.0, 1.0));
        write(&dir, step, step as f64 / 100.0, &scene, dx, &jet);
    }
    let options = AnalyseOptions { plots: false, ..AnalyseOptions::default() };
    let s = analyse(&dir, &options).unwrap();
    let half = 4.0 * alpha * (std::f64::consts::LN_2 / (2.0 * pi)).sqrt();
    assert!(
        rel(s.spreading_half_centred, half) < 0.015,
        "centred db_1/2/dz {} against {half}",
        s.spreading_half_centred
    );

    let (head, rows) = read_profiles(&dir.join("analysis"));
    let (iz, ib, ic, isw) =
        (column(&head, "z"), column(&head, "b_half"), column(&head, "b_half_centred"), column(&head, "sway"));
    let mut widened = 0;
    for r in rows.iter().filter(|r| r[iz] >= 0.25 && r[iz] <= 1.2) {
        let z = r[iz];
        let bh = b_g(z) * std::f64::consts::LN_2.sqrt();
        assert!(rel(r[ic], bh) < 0.01, "centred b_1/2({z}) = {} against {bh}", r[ic]);
        assert!(rel(r[isw], a) < 1e-6, "sway({z}) = {} against {a}", r[isw]);
        // The mixture's own half-width, from its value on the axis (bisection on the exact profile).
        let mix = |x: f64| 0.5 * (gauss(x - a, z) + gauss(x + a, z));
        let (mut lo, mut hi) = (0.0, 3.0 * b_g(z));
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if mix(mid) > 0.5 * mix(0.5 * dx) { lo = mid } else { hi = mid }
        }
        assert!(rel(r[ib], lo) < 0.02, "mean b_1/2({z}) = {} against the mixture's {lo}", r[ib]);
        widened += usize::from(r[ib] > 1.05 * bh);
    }
    assert!(widened > 10, "the sway should widen the mean profile low down, where a/b_g is largest");
    let expected = rows.iter().filter(|r| r[iz] >= s.fit_range.0 && r[iz] <= s.fit_range.1).map(|r| a / r[ic]);
    let expected: Vec<f64> = expected.collect();
    let mean = expected.iter().sum::<f64>() / expected.len() as f64;
    assert!(rel(s.sway_over_b_half, mean) < 1e-6, "sway/b_1/2 {} against {mean}", s.sway_over_b_half);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The MTT line plume (REFERENCE.md) with Gaussian profiles, alpha 0.11 and F0 = 0.0125: Q = (2 alpha)^(2/3)
/// F^(1/3) z, M = (2 alpha)^(1/3) F^(2/3) z, F constant; w and b of the same width b_g: F = (pi/2)^(1/2)
/// w_c g_c b_g. Around it, out to r = 0.35, a uniform upward co-flow `coflow` (a box's circulation),
/// and a weak return flow beyond. Returns its analysis.
fn analyse_line_plume(name: &str, coflow: f64) -> Summary {
    let dx = 0.005;
    // A source of its own, whatever the shipped scene's: F0 = W w0 b0 = 0.05 x 0.1 x 2.5.
    let mut keys = old_box(dx, 1.5);
    keys.extend([("source.velocity", toml::Value::Float(0.1)), ("source.buoyancy", toml::Value::Float(2.5))]);
    let scene = case_text("plume_2d_quick.toml", &keys);
    let (alpha, f0, xc): (f64, f64, f64) = (0.11, 0.0125, 0.5);
    let pi = std::f64::consts::PI;
    let q = |z: f64| (2.0 * alpha).powf(2.0 / 3.0) * f0.cbrt() * z;
    let m = |z: f64| (2.0 * alpha).cbrt() * f0.powf(2.0 / 3.0) * z;
    let b_g = |z: f64| q(z) * q(z) / m(z) / (2.0 * pi).sqrt();
    let w_c = |z: f64| q(z) / (pi.sqrt() * b_g(z));
    let g_c = |z: f64| f0 / ((0.5 * pi).sqrt() * w_c(z) * b_g(z));
    let plume = |x: f64, z: f64| {
        let r = (x - xc).abs();
        let e = (-(r / b_g(z)).powi(2)).exp();
        if r < 3.0 * b_g(z) {
            (w_c(z) * e + coflow, g_c(z) * e, e)
        } else if r < 0.35 && coflow > 0.0 {
            (w_c(z) * e + coflow, 0.0, 0.0)
        } else {
            (-0.005, 0.0, 0.0)
        }
    };
    let dir = test_dir(name);
    let lattice = lattice_2d(1.0, 1.5, dx, plume);
    write(&dir, 10, 1.0, &scene, dx, &lattice);
    let opts = AnalyseOptions { plots: false, ..Default::default() };
    let s = analyse(&dir, &opts).unwrap();
    let _ = std::fs::remove_dir_all(&dir);
    s
}

#[test]
fn planar_gaussian_plume_gives_back_constant_buoyancy_flux_and_alpha() {
    let (alpha, f0) = (0.11, 0.0125);
    let s = analyse_line_plume("plume2d", 0.0);
    assert_eq!(s.kind, FlowKind::Plume);
    assert!(rel(s.f0, f0) < 1e-12, "the scene's F0 = A w0 b0 = 0.05 x 0.1 x 2.5");
    assert!(rel(s.f_mean, f0) < 0.005, "F {}", s.f_mean);
    assert!(s.f_deviation < 0.005, "F varies by {}", s.f_deviation);
    assert!((s.exponent_m - 1.0).abs() < 0.01, "M ~ z^{}", s.exponent_m);
    // Its virtual origin is the source, so the exponent about it is the same.
    assert!((s.exponent_m_virtual - 1.0).abs() < 0.02, "M ~ (z - z_v)^{}", s.exponent_m_virtual);
    assert!((s.exponent_q - 1.0).abs() < 0.01, "Q ~ z^{}", s.exponent_q);
    assert!(s.exponent_wc.abs() < 0.02, "w_c ~ z^{}", s.exponent_wc);
    assert!(rel(s.alpha, alpha) < 0.01, "alpha {}", s.alpha);
    // The Gaussian definition's fluxes come from w_c and the interpolated half-width (1 % above).
    assert!(rel(s.alpha_gauss, alpha) < 0.02, "Gaussian alpha {}", s.alpha_gauss);
    assert!(rel(s.spreading_top_hat, 2.0 * alpha) < 0.01, "db/dz {}", s.spreading_top_hat);
}

#[test]
fn a_co_flow_inflates_the_integral_alpha_but_not_the_gaussian_one() {
    // A co-flow of 0.02, 3.7 % of the plume's w_c = 0.543, adds 0.014 to every integral Q. The Gaussian fit sees w_c 3.7 % and b_1/2 2.7 % higher (the half-velocity point
    // moves out), which scales Q_g and M_g by constant factors: alpha_g = alpha (1.065)^2/1.104 = 1.027
    // alpha (worked out for this profile); 4 % allows the interpolation's 1 %.
    let alpha = 0.11;
    let s = analyse_line_plume("plume2d_coflow", 0.02);
    assert!(rel(s.alpha_gauss, alpha) < 0.04, "Gaussian alpha {}", s.alpha_gauss);
    // The integral takes the co-flow in (Q gains 0.02 x 0.7 at every height): several times further off.
    assert!(
        rel(s.alpha, alpha) > 3.0 * rel(s.alpha_gauss, alpha),
        "integral alpha {}, Gaussian {}",
        s.alpha,
        s.alpha_gauss
    );
}

/// A round Gaussian top-hat MTT jet (REFERENCE.md): Q = 2 alpha M^(1/2) (z - z_v), b = Q/M^(1/2) = 2 alpha
/// (z - z_v). A Gaussian w = w_c exp(-r^2/b_g^2) has, without pi, Q = w_c b_g^2, M = w_c^2 b_g^2/2,
/// so b = 2^(1/2) b_g. The virtual origin z_v = -0.3 keeps b_g >= 5 dx on a small box; the alpha
/// fit (an integral of dQ/dz) does not depend on the origin. Cut off at r = ROUND_CUT = 0.19 (a weak return flow
/// beyond): that truncates Q by exp(-0.19^2/b_g^2), below 0.7 %. One snapshot per entry of `scales`
/// (its velocities times that factor, at t = 0.5, 1.0, ...), all in the window. Returns the analysis,
/// w_c(z), b_g(z).
/// Spacing of the synthetic round flows: a 0.4 m cube, the axis at (0.2, 0.2).
const ROUND_DX: f64 = 0.01;

/// A 3-D shipped scene resized to the synthetic round flows' cube.
fn round_scene(name: &str) -> String {
    case_text(
        name,
        &[
            ("particles.spacing", toml::Value::Float(ROUND_DX)),
            ("domain.max", toml::Value::Array(vec![0.4.into(), 0.4.into(), 0.4.into()])),
            ("source.centre", toml::Value::Array(vec![0.2.into(), 0.2.into()])),
        ],
    )
}

/// The cube's lattice with (w, b) = flow(r, z) at distance r from the axis and height z.
fn round_lattice(flow: impl Fn(f64, f64) -> (f64, f64)) -> Vec<P> {
    let n = (0.4 / ROUND_DX).round() as usize;
    let mut particles = Vec::with_capacity(n * n * n);
    for i in 0..n {
        for j in 0..n {
            let (x, y) = ((i as f64 + 0.5) * ROUND_DX, (j as f64 + 0.5) * ROUND_DX);
            let r = ((x - 0.2).powi(2) + (y - 0.2).powi(2)).sqrt();
            for k in 0..n {
                let z = (k as f64 + 0.5) * ROUND_DX;
                let (w, b) = flow(r, z);
                particles.push(P { x: vec![x, y, z], u: vec![0.0, 0.0, w], b, c: 0.0, kind: 0 });
            }
        }
    }
    particles
}

/// The synthetic round flows' cut-off radius and the uniform return flow (no buoyancy) beyond it.
const ROUND_CUT: f64 = 0.19;
const ROUND_RETURN: f64 = -0.002;

/// A Gaussian round flow, (w, b) = (w_c(z), g_c(z)) exp(-(r/b_g(z))^2) inside the cut-off radius.
fn gaussian_round_flow(b_g: impl Fn(f64) -> f64, w_c: impl Fn(f64) -> f64, g_c: impl Fn(f64) -> f64) -> Vec<P> {
    round_lattice(|r, z| {
        let shape = (-(r / b_g(z)).powi(2)).exp();
        if r < ROUND_CUT { (w_c(z) * shape, g_c(z) * shape) } else { (ROUND_RETURN, 0.0) }
    })
}

fn synthetic_round_jet(
    tag: &str,
    alpha: f64,
    scales: &[f64],
) -> (Summary, PathBuf, impl Fn(f64) -> f64, impl Fn(f64) -> f64) {
    let dx = ROUND_DX;
    let scene = round_scene("jet_3d_quick.toml");
    let (m0, z_v): (f64, f64) = (0.0036, -0.3);
    let b_g = move |z: f64| 2f64.sqrt() * alpha * (z - z_v);
    let w_c = move |z: f64| (2.0 * m0).sqrt() / b_g(z);
    let particles = gaussian_round_flow(b_g, w_c, |_| 0.0);
    let dir = test_dir(tag);
    for (i, scale) in scales.iter().enumerate() {
        let scaled: Vec<P> =
            particles.iter().map(|p| P { u: p.u.iter().map(|u| u * scale).collect(), ..p.clone() }).collect();
        write(&dir, 5 * (i as u64 + 1), 0.5 * (i as f64 + 1.0), &scene, dx, &scaled);
    }
    let opts = AnalyseOptions { plots: false, fit_range: Some((0.05, 0.3)), from: Some(0.5), ..Default::default() };
    (analyse(&dir, &opts).unwrap(), dir, w_c, b_g)
}

#[test]
fn round_gaussian_jet_uses_the_no_pi_convention() {
    let (alpha, m0, z_v, r_cut): (f64, f64, f64, f64) = (0.1, 0.0036, -0.3, ROUND_CUT);
    let (s, dir, w_c, b_g) = synthetic_round_jet("jet3d", alpha, &[1.0]);
    assert_eq!(s.dimension, 3);
    assert!(rel(s.alpha, alpha) < 0.02, "alpha {}", s.alpha);
    assert!(rel(s.spreading_top_hat, 2.0 * alpha) < 0.02, "db/dz {}", s.spreading_top_hat);
    assert!(rel(s.virtual_origin, z_v) < 0.05, "virtual origin {}", s.virtual_origin);
    // The half-width's line has the same origin (b_1/2 = (ln 2)^(1/2) b_g), and about it w_c falls as 1/z.
    assert!(rel(s.virtual_origin_half, z_v) < 0.05, "b_1/2 origin {}", s.virtual_origin_half);
    assert!((s.exponent_wc_half_origin + 1.0).abs() < 0.05, "w_c exponent {}", s.exponent_wc_half_origin);
    assert!(rel(s.m_mean, m0) < 0.01, "M {}", s.m_mean);
    // w_c (z - z_v) = M^(1/2)/alpha, so B = w_c (z - z_v)/(w0 d) with d = 2 A^(1/2), A = Q0/w0 (w0 = 1).
    let decay = m0.sqrt() / (alpha * 2.0 * s.q0.sqrt());
    assert!(rel(s.decay_constant, decay) < 0.025, "B {} against {decay}", s.decay_constant);
    // On the axis in both horizontal directions: no sway, and the centred profile is the mean one.
    assert!(s.sway_over_b_half < 1e-9, "sway {} of b_1/2", s.sway_over_b_half);
    assert!(rel(s.spreading_half_centred, s.spreading_half) < 1e-9, "centred {}", s.spreading_half_centred);
    let out = dir.join("analysis");
    let (head, rows) = read_profiles(&out);
    let (iz, iq, iw) = (column(&head, "z"), column(&head, "Q"), column(&head, "w_c"));
    for r in rows.iter().filter(|r| r[iz] >= 0.05 && r[iz] <= 0.3) {
        let z = r[iz];
        let q = w_c(z) * b_g(z).powi(2) * (1.0 - (-(r_cut / b_g(z)).powi(2)).exp());
        assert!(rel(r[iq], q) < 0.01, "Q({z}) = {} against {q}", r[iq]);
        assert!(rel(r[iw], w_c(z)) < 0.025, "w_c({z}) = {} against {}", r[iw], w_c(z));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_jet_s_pressure_excess_completes_its_flow_force() {
    // A Gaussian jet whose velocities are s(z) times a constant-M jet's and whose pressure is
    // (1 - s^2) rho w_g^2 inside it (the ambient's 0 outside): M varies as s^2, but w^2 + p/rho is the
    // constant-M jet's at every particle, so M + M_pressure must be that jet's M at every height (to
    // the midpoint rule's 1e-3, with 1 % for the bins straddling the jet's cut-off radius). Over the
    // reference gravity's hydrostatic pressure, so the head's change with height is the jet's own: the
    // pressure force on the jet region is then -d/dz of the integral of (1 - s^2) w_g^2 dA, what
    // M gains (to the bands' central differences, O(dz^2)).
    let dx = ROUND_DX;
    let scene = round_scene("jet_3d_quick.toml");
    let rest = hydrostatic(&scene);
    let (alpha, m0, z_v, r_cut): (f64, f64, f64, f64) = (0.1, 0.0036, -0.3, ROUND_CUT);
    let b_g = |z: f64| 2f64.sqrt() * alpha * (z - z_v);
    let w_g = |r: f64, z: f64| (2.0 * m0).sqrt() / b_g(z) * (-(r / b_g(z)).powi(2)).exp();
    let s = |z: f64| 1.0 + 2.0 * z;
    let mut pressure = Vec::new();
    let particles = gaussian_round_flow(b_g, |z| s(z) * (2.0 * m0).sqrt() / b_g(z), |_| 0.0);
    for p in &particles {
        let (x, y, z) = (p.x[0] - 0.2, p.x[1] - 0.2, p.x[2]);
        let r = (x * x + y * y).sqrt();
        pressure.push(rest(z) + if r < r_cut { (1.0 - s(z).powi(2)) * w_g(r, z).powi(2) } else { 0.0 });
    }
    let dir = test_dir("jet3d-pressure");
    write_with_pressure(&dir, 5, 0.5, &scene, dx, &particles, &pressure);
    let opts = AnalyseOptions { plots: false, fit_range: Some((0.05, 0.3)), from: Some(0.5), ..Default::default() };
    analyse(&dir, &opts).unwrap();
    let (head, rows) = read_profiles(&dir.join("analysis"));
    let (iz, im, ip) = (column(&head, "z"), column(&head, "M"), column(&head, "M_pressure"));
    let ipf = column(&head, "pressure_force");
    let m_constant = |z: f64| m0 * (1.0 - (-2.0 * (r_cut / b_g(z)).powi(2)).exp());
    let excess = |z: f64| (1.0 - s(z).powi(2)) * m_constant(z);
    let mut checked = 0;
    for r in rows.iter().filter(|r| r[iz] >= 0.05 && r[iz] <= 0.3) {
        let z = r[iz];
        assert!(
            rel(r[im] + r[ip], m_constant(z)) < 0.01,
            "M + M_pressure at {z}: {} against {}",
            r[im] + r[ip],
            m_constant(z)
        );
        assert!(rel(r[im], s(z).powi(2) * m_constant(z)) < 0.01, "M at {z}: {}", r[im]);
        let force = -(excess(z + 1e-4) - excess(z - 1e-4)) / 2e-4;
        assert!(rel(r[ipf], force) < 0.02, "pressure force at {z}: {} against {force}", r[ipf]);
        checked += 1;
    }
    assert!(checked >= 5, "{checked} bands checked");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_plume_s_buoyancy_force_is_the_integral_of_b_over_the_jet() {
    // A Gaussian round plume, b = g_c(z) exp(-(r/b_g)^2) out to the cut-off radius (no buoyancy in the
    // return flow beyond it): the integral of b dA over the jet, in the round no-pi convention, is
    // g_c b_g^2 (1 - exp(-(r_cut/b_g)^2)) (to the midpoint rule's 1e-3, with 1 % for the bins straddling
    // the cut-off).
    let scene = round_scene("plume_3d_quick.toml");
    let (z_v, r_cut): (f64, f64) = (-0.3, ROUND_CUT);
    let b_g = |z: f64| 0.1 * (z - z_v);
    let g_c = |z: f64| 0.02 / (z - z_v).powf(5.0 / 3.0);
    let particles = gaussian_round_flow(b_g, |z| 0.5 * (z - z_v).powf(-1.0 / 3.0), g_c);
    let dir = test_dir("plume3d-buoyancy-force");
    write(&dir, 5, 0.5, &scene, ROUND_DX, &particles);
    let opts = AnalyseOptions { plots: false, fit_range: Some((0.05, 0.3)), from: Some(0.5), ..Default::default() };
    analyse(&dir, &opts).unwrap();
    let (head, rows) = read_profiles(&dir.join("analysis"));
    let (iz, ig) = (column(&head, "z"), column(&head, "buoyancy_force"));
    let mut checked = 0;
    for r in rows.iter().filter(|r| r[iz] >= 0.05 && r[iz] <= 0.3) {
        let z = r[iz];
        let expected = g_c(z) * b_g(z).powi(2) * (1.0 - (-(r_cut / b_g(z)).powi(2)).exp());
        assert!(rel(r[ig], expected) < 0.01, "buoyancy force at {z}: {} against {expected}", r[ig]);
        checked += 1;
    }
    assert!(checked >= 5, "{checked} bands checked");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_return_flow_s_shear_and_fluctuations_at_the_edge_close_the_jet_s_momentum_budget() {
    // A jet of fixed width whose mean profile crosses w = 0 at r_x into a return flow, w = A(z)
    // (e^-(r/b)^2 - e0), and two snapshots fluctuating about it by w' = +-delta, u_r' = +-eps (so that
    // mean(u_r w) = eps delta). The jet region ends at the face R of the bin holding the crossing
    // (r_x = b ln(1/e0)^(1/2) = 0.124 lies 0.4 of a 0.01 bin past R = 0.12, and that bin's mean w is
    // negative), where the shear differs from the crossing's by 6 %.
    // Out to R its M is c_M A^2 + delta^2 R^2 (the second term constant with height), the shear on
    // its face 2 R nu dw/dr(R) = c_S A and the advection out through it -2 R eps delta = a, with
    // s = (R/b)^2, c_M = b^2 ((1 - e^-2s)/2 - 2 e0 (1 - e^-s) + e0^2 s) and c_S = -4 nu s e^-s.
    // A(z) solving 2 c_M A dA/dz = c_S A + a makes the face's two terms take all the momentum the jet
    // loses: the budget's residual is zero, to the bins' 1e-5 in M and the slope's 0.3 % at the face
    // (the bins' chord moved from its midpoint by the fitted curvature, O(dr^2)): within 1 %.
    let scene = round_scene("jet_3d_quick.toml");
    let case = Case::from_text(Path::new("jet_3d_quick.toml"), &scene).unwrap();
    assert!(case.effects.eddy_profile.is_none(), "the round jet's nu_T is one constant");
    let nu = case.effects.viscosity.unwrap();
    let (b, e0, delta, eps, face): (f64, f64, f64, f64, f64) = (0.0817, 0.1, 0.05, 0.1, 0.12);
    let s_face = (face / b).powi(2);
    let c_m = b * b * (0.5 * (1.0 - (-2.0 * s_face).exp()) - 2.0 * e0 * (1.0 - (-s_face).exp()) + e0 * e0 * s_face);
    let (c_s, a) = (-4.0 * nu * s_face * (-s_face).exp(), -2.0 * face * eps * delta);
    let amplitude = |z: f64| {
        let slope = |amp: f64| (c_s * amp + a) / (2.0 * c_m * amp);
        let (steps, mut amp) = (400, 1.0);
        let h = z / steps as f64;
        for _ in 0..steps {
            let k1 = slope(amp);
            let k2 = slope(amp + 0.5 * h * k1);
            let k3 = slope(amp + 0.5 * h * k2);
            amp += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + slope(amp + h * k3));
        }
        amp
    };
    let layers: Vec<f64> =
        (0..(0.4 / ROUND_DX).round() as usize).map(|k| amplitude((k as f64 + 0.5) * ROUND_DX)).collect();
    let dir = test_dir("jet3d-edge-budget");
    for (step, sign) in [(5u64, 1.0), (6, -1.0)] {
        let mut particles = round_lattice(|r, z| {
            let amp = layers[(z / ROUND_DX - 0.5).round() as usize];
            (amp * ((-(r / b).powi(2)).exp() - e0) + sign * delta, 0.0)
        });
        for p in &mut particles {
            let (dx, dy) = (p.x[0] - 0.2, p.x[1] - 0.2);
            let r = (dx * dx + dy * dy).sqrt();
            (p.u[0], p.u[1]) = (sign * eps * dx / r, sign * eps * dy / r);
        }
        write(&dir, step, 0.25 * step as f64 - 0.75, &scene, ROUND_DX, &particles);
    }
    let (s, head, bands) = analyse_range(&dir, (0.05, 0.3), false);
    let (iz, is, ia) = (column(&head, "z"), column(&head, "edge_shear"), column(&head, "edge_advection"));
    for r in &bands {
        let region = r[column(&head, "edge")];
        assert!((region - face).abs() < 1e-9, "the jet region at {} ends at {region}, not {face}", r[iz]);
        let expected = c_s * amplitude(r[iz]);
        assert!(rel(r[is], expected) < 0.01, "edge shear at {}: {} against {expected}", r[iz], r[is]);
        assert!(rel(r[ia], a) < 0.01, "edge advection at {}: {} against {a}", r[iz], r[ia]);
    }
    assert!(bands.len() >= 5, "{} bands checked", bands.len());
    // The terms' integrals over the bands' span, over M_mean: each about a tenth of M here.
    let (za, zb) = (bands[0][iz], bands[bands.len() - 1][iz]);
    let shear = -c_s / s.m_mean
        * bands
            .windows(2)
            .map(|w| 0.5 * (amplitude(w[0][iz]) + amplitude(w[1][iz])) * (w[1][iz] - w[0][iz]))
            .sum::<f64>();
    let advection = -a * (zb - za) / s.m_mean;
    assert!(rel(s.m_edge_shear_loss, shear) < 0.01, "shear loss {} against {shear}", s.m_edge_shear_loss);
    assert!(
        rel(s.m_edge_advection_loss, advection) < 0.01,
        "advection loss {} against {advection}",
        s.m_edge_advection_loss
    );
    let lost = s.m_edge_shear_loss + s.m_edge_advection_loss;
    assert!(
        s.m_budget_residual.abs() < 0.02 * lost,
        "the budget leaves {} of M_mean against {lost}",
        s.m_budget_residual
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_jet_still_accelerating_shows_its_momentum_gain_in_the_budget() {
    // w = (1 + k t) w_g(r, z) over four snapshots, two in each half of the window: the jet region's
    // vertical momentum per unit height, Q, grows at k Q / (1 + k t_mean) with Q the window's mean, so
    // M_unsteady = -k / (1 + k t_mean) x integral of Q dz over the fit range / M_mean (trapezoidal over
    // the bands, as the analysis; to rounding).
    let scene = round_scene("jet_3d_quick.toml");
    let (z_v, k): (f64, f64) = (-0.3, 0.2);
    let b_g = |z: f64| 0.1 * (z - z_v);
    let dir = test_dir("jet3d-unsteady");
    let times = [1.0, 1.25, 1.5, 1.75];
    for (step, &t) in times.iter().enumerate() {
        // The whole flow, return flow included, speeding up.
        let particles: Vec<P> = gaussian_round_flow(b_g, |z| 0.06 / (z - z_v), |_| 0.0)
            .into_iter()
            .map(|p| P { u: p.u.iter().map(|u| (1.0 + k * t) * u).collect(), ..p })
            .collect();
        write(&dir, step as u64, t, &scene, ROUND_DX, &particles);
    }
    let (z0, z1) = (0.05, 0.3);
    let opts = AnalyseOptions { plots: false, fit_range: Some((z0, z1)), from: Some(1.0), ..Default::default() };
    let s = analyse(&dir, &opts).unwrap();
    let (head, rows) = read_profiles(&dir.join("analysis"));
    let (iz, iq) = (column(&head, "z"), column(&head, "Q"));
    let bands: Vec<&Vec<f64>> = rows.iter().filter(|r| r[iz] >= z0 && r[iz] <= z1).collect();
    assert!(bands.len() >= 5, "{} bands", bands.len());
    let integral: f64 = bands.windows(2).map(|p| 0.5 * (p[0][iq] + p[1][iq]) * (p[1][iz] - p[0][iz])).sum();
    let t_mean = times.iter().sum::<f64>() / times.len() as f64;
    let expected = -k / (1.0 + k * t_mean) * integral / s.m_mean;
    assert!(rel(s.m_unsteady, expected) < 0.01, "M_unsteady {} against {expected}", s.m_unsteady);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_jet_still_settling_is_told_apart_from_a_steady_one() {
    // Four snapshots, two in each half of the window. Steady: the halves are the same jet. Settling:
    // the second half's velocities 5 % faster, so its M is 1.05^2 = 1.1025 times the first's, and the
    // drift (M_2 - M_1)/mean M = 0.1025/1.05125 = 0.0975, whatever the profile.
    use plumesph::analyse::STEADY_DRIFT;
    use plumesph::commands::validate::{Outcome, round_checks};
    let steady_check = |s: &Summary| {
        round_checks("jet_3d", s).into_iter().find(|c| c.quantity.starts_with("M drift")).unwrap().outcome
    };
    let (steady, dir, _, _) = synthetic_round_jet("jet3d-steady", 0.085, &[1.0; 4]);
    assert_eq!(steady.window_snapshots, 4);
    assert!(steady.m_drift < 1e-9, "steady jet drifts by {}", steady.m_drift);
    assert_eq!(steady_check(&steady), Outcome::Pass);
    let _ = std::fs::remove_dir_all(&dir);
    let (settling, dir, _, _) = synthetic_round_jet("jet3d-settling", 0.085, &[1.0, 1.0, 1.05, 1.05]);
    assert!(rel(settling.m_drift, 0.1025 / 1.05125) < 0.01, "drift {}", settling.m_drift);
    assert!(settling.m_drift > STEADY_DRIFT);
    assert_eq!(steady_check(&settling), Outcome::Fail);
    let _ = std::fs::remove_dir_all(&dir);
    // One snapshot: no halves, no steadiness shown, so the check cannot pass.
    let (single, dir, _, _) = synthetic_round_jet("jet3d-single", 0.085, &[1.0]);
    assert!(single.m_drift.is_nan());
    assert_eq!(steady_check(&single), Outcome::Fail);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn validate_round_checks_pass_a_jet_as_the_experiments_and_fail_a_wider_one() {
    // A Gaussian jet of top-hat alpha 0.085 spreads at (ln 2)^(1/2) 2^(1/2) alpha = 0.100 and decays
    // with B = 1/(2 alpha) = 5.9 (for M0 = A w0^2): inside both of `validate --3d`'s bands (0.0846-0.1056,
    // 5.22-6.67). At alpha 0.1 it spreads at 0.118 and decays with B = 5.0: both checks fail.
    use plumesph::commands::validate::{Outcome, round_checks};
    let outcome = |s: &Summary, start: &str| {
        round_checks("jet_3d", s).into_iter().find(|c| c.quantity.starts_with(start)).unwrap().outcome
    };
    for (alpha, expect) in [(0.085, Outcome::Pass), (0.1, Outcome::Fail)] {
        let (s, dir, _, _) = synthetic_round_jet(&format!("jet3d-checks-{alpha}"), alpha, &[1.0]);
        assert_eq!(outcome(&s, "M(z) constant"), Outcome::Pass, "alpha {alpha}: M {}", s.m_deviation);
        assert_eq!(outcome(&s, "spreading rate"), expect, "alpha {alpha}: {}", s.spreading_half);
        assert_eq!(outcome(&s, "centreline decay"), expect, "alpha {alpha}: B {}", s.decay_constant);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

#[test]
fn stratified_rise_and_spreading_heights_of_a_synthetic_intrusion() {
    // A column of marked fluid up to z = 0.5 (plus four strays at 0.8, which the 5th-highest rule
    // ignores) and an intrusion with its centre at z = 0.35 reaching 0.4 from the axis: z_max = 0.5 to
    // within a lattice row, z_n = 0.35 to within half a band (dx), the lateral extent 0.4.
    let dx = 0.005;
    let scene = case_text("stratified_plume_2d_quick.toml", &old_box(dx, 1.0));
    let xc = 0.5;
    let field = |x: f64, z: f64| {
        let r = (x - xc).abs();
        let column = r < 0.02 && z < 0.5;
        let intrusion = r < 0.4 && (z - 0.35).abs() < 0.03;
        let stray = (0.8..0.8 + dx).contains(&z) && r < 0.01;
        (0.0, 0.0, if column || intrusion || stray { 0.5 } else { 0.0 })
    };
    let dir = test_dir("stratified");
    write(&dir, 1, 1.0, &scene, dx, &lattice_2d(1.0, 1.0, dx, field));
    let s = analyse(&dir, &AnalyseOptions { plots: false, ..Default::default() }).unwrap();
    assert_eq!(s.kind, FlowKind::StratifiedPlume);
    assert!((s.z_max - 0.5).abs() <= dx, "z_max {}", s.z_max);
    assert!((s.z_n - 0.35).abs() <= dx, "z_n {}", s.z_n);
    let series = std::fs::read_to_string(dir.join("analysis/timeseries.csv")).unwrap();
    let row: Vec<f64> = series.lines().nth(1).unwrap().split(',').map(|v| v.parse().unwrap()).collect();
    assert!((row[5] - 0.4).abs() <= dx, "lateral extent {}", row[5]);
    // No upward flow: no jet to fit, and the theory falls back to the scene's alpha.
    assert!(s.alpha.is_nan());
    assert!(s.z_max_theory.is_finite());
    // --mtt-alpha sets the alpha of the MTT heights (z_max ~ alpha^(-1/3) in 2-D); a bad one is refused.
    let half = s.alpha_scene / 2.0;
    let given = analyse(&dir, &AnalyseOptions { plots: false, mtt_alpha: Some(half), ..Default::default() }).unwrap();
    assert_eq!(given.alpha_theory, half);
    assert!(
        rel(given.z_max_theory / s.z_max_theory, 2f64.cbrt()) < 1e-9,
        "{} against {}",
        given.z_max_theory,
        s.z_max_theory
    );
    let bad = analyse(&dir, &AnalyseOptions { plots: false, mtt_alpha: Some(-0.1), ..Default::default() });
    assert!(bad.unwrap_err().to_string().contains("--mtt-alpha -0.1"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_mean_fluxes_give_mtt_s_rise_and_neutral_heights() {
    // MTT's heights are those of the time-averaged plume: z_max where M reaches zero, z_n where F
    // changes sign. A synthetic column rising at w = 0.1 to z = 0.6, buoyant (b = 0.2) below 0.4 and
    // heavier than its surroundings (b = -0.1) above: z_M = 0.6 and z_F = 0.4, each to within a band.
    let dx = 0.005;
    let scene = case_text("stratified_plume_2d_quick.toml", &old_box(dx, 1.0));
    let field = |x: f64, z: f64| {
        let column = (x - 0.5).abs() < 0.03 && z < 0.6;
        let b = if z < 0.4 { 0.2 } else { -0.1 };
        if column { (0.1, b, 0.5) } else { (0.0, 0.0, 0.0) }
    };
    let dir = test_dir("flux-heights");
    write(&dir, 1, 1.0, &scene, dx, &lattice_2d(1.0, 1.0, dx, field));
    let s = analyse(&dir, &AnalyseOptions { plots: false, ..Default::default() }).unwrap();
    let (_, rows) = read_profiles(&dir.join("analysis"));
    let dz = rows[1][0] - rows[0][0];
    assert!((s.z_m - 0.6).abs() <= dz, "z_M {} (bands of {dz})", s.z_m);
    assert!((s.z_f - 0.4).abs() <= dz, "z_F {} (bands of {dz})", s.z_f);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_rise_height_below_the_fit_range_still_gives_the_heights() {
    // The quick 3-D stratified plume's case: its rise height is so low that 5 source widths (0.25 here)
    // lie above 80 % of it (0.8 x 0.3), so the default range is empty. The heights need no fit: the
    // analysis goes on, with NaN fits and the scene's alpha in the MTT heights.
    let dx = 0.005;
    let scene = case_text("stratified_plume_2d_quick.toml", &old_box(dx, 1.0));
    let field = |x: f64, z: f64| {
        let r = (x - 0.5).abs();
        let marked = (r < 0.02 && z < 0.3) || (r < 0.3 && (z - 0.2).abs() < 0.02);
        (0.0, 0.0, if marked { 0.5 } else { 0.0 })
    };
    let dir = test_dir("low-rise");
    write(&dir, 1, 1.0, &scene, dx, &lattice_2d(1.0, 1.0, dx, field));
    let s = analyse(&dir, &AnalyseOptions { plots: false, ..Default::default() }).unwrap();
    assert!(s.fit_range.0 >= s.fit_range.1, "the default range {:?} should be empty", s.fit_range);
    assert!((s.z_max - 0.3).abs() <= dx, "z_max {}", s.z_max);
    assert!((s.z_n - 0.2).abs() <= dx, "z_n {}", s.z_n);
    assert_eq!(s.fit_points, 0);
    assert!(s.alpha.is_nan() && s.alpha_theory == s.case.entrainment.unwrap(), "alpha {}", s.alpha_theory);
    // A range the user gives must still be a range.
    let e =
        analyse(&dir, &AnalyseOptions { plots: false, fit_range: Some((0.2, 0.1)), ..Default::default() }).unwrap_err();
    assert!(format!("{e:#}").contains("is empty"), "{e:#}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn bad_run_directories_say_what_to_do() {
    let err = |dir: &Path| format!("{:#}", analyse(dir, &AnalyseOptions::default()).unwrap_err());

    let missing = std::env::temp_dir().join(format!("plumesph-analyse-{}-missing", std::process::id()));
    let e = err(&missing);
    assert!(e.contains("no such run directory") && e.contains("plumesph run"), "{e}");

    let empty = test_dir("empty");
    let e = err(&empty);
    assert!(e.contains("no snapshots") && e.contains("plumesph run CASE --out"), "{e}");

    // A scene without a source (the Taylor-Green vortex).
    let tg = test_dir("no-source");
    let scene = case_text("taylor_green_2d.toml", &[]);
    let lattice = vec![P { x: vec![0.5, 0.5], u: vec![0.0, 0.0], b: 0.0, c: 0.0, kind: 0 }];
    write(&tg, 0, 0.0, &scene, 0.02, &lattice);
    let e = err(&tg);
    assert!(e.contains("snap_00000000.h5") && e.contains("analyse needs a jet or plume run"), "{e}");

    // Snapshots of two different scenes in one directory.
    let mixed = test_dir("mixed");
    let jet = case_text("jet_2d_quick.toml", &[]);
    let plume = case_text("plume_2d_quick.toml", &[]);
    let one = vec![P { x: vec![0.5, 0.5], u: vec![0.0, 0.1], b: 0.0, c: 0.0, kind: 0 }];
    write(&mixed, 0, 0.0, &jet, 0.0125, &one);
    write(&mixed, 7, 1.0, &plume, 0.0125, &one);
    let e = err(&mixed);
    assert!(e.contains("snap_00000007.h5") && e.contains("different scene"), "{e}");

    // A snapshot holding a NaN velocity would turn every average it enters into NaN.
    let nan = test_dir("nan");
    let bad = vec![P { x: vec![0.5, 0.5], u: vec![0.0, f64::NAN], b: 0.0, c: 0.0, kind: 0 }];
    write(&nan, 0, 0.0, &jet, 0.0125, &one);
    write(&nan, 3, 0.5, &jet, 0.0125, &bad);
    let e = err(&nan);
    assert!(e.contains("snap_00000003.h5") && e.contains("`velocity` field holds NaN") && e.contains("--to"), "{e}");

    // A fit range above the domain's top (the quick jet's box is 1.25 high).
    let e = format!(
        "{:#}",
        analyse(&one_jet_snapshot(&jet, &one), &AnalyseOptions { fit_range: Some((0.1, 100.0)), ..Default::default() })
            .unwrap_err()
    );
    assert!(e.contains("reaches outside the domain") && e.contains("--fit-range"), "{e}");

    for d in [empty, tg, mixed, nan] {
        let _ = std::fs::remove_dir_all(d);
    }
}

/// A directory holding one jet snapshot of the given particles.
fn one_jet_snapshot(scene: &str, particles: &[P]) -> PathBuf {
    let dir = test_dir("fit-range");
    write(&dir, 0, 0.0, scene, 0.0125, particles);
    dir
}

#[test]
fn a_plume_from_a_finite_source_follows_mtt_integrated_from_that_source() {
    // The MTT line plume of a point source z_v below a finite one (alpha 0.11, F0 = 0.0125): the
    // source's fluxes are the point plume's at z_v (width 2 alpha z_v = 0.03, six lattice columns),
    // and the profiles the point plume's at z + z_v. profiles.csv's Q_mtt and M_mtt, integrated from
    // the source, must give them back: the fit's exponents about the source would not (z_v/z shifts them).
    let (dx, alpha, f0, xc): (f64, f64, f64, f64) = (0.005, 0.11, 0.0125, 0.5);
    let zv = 0.03 / (2.0 * alpha);
    let pi = std::f64::consts::PI;
    let q = |z: f64| (2.0 * alpha).powf(2.0 / 3.0) * f0.cbrt() * (z + zv);
    let m = |z: f64| (2.0 * alpha).cbrt() * f0.powf(2.0 / 3.0) * (z + zv);
    let mut keys = old_box(dx, 1.5);
    keys.extend([
        ("source.width", toml::Value::Float(q(0.0) * q(0.0) / m(0.0))),
        ("source.velocity", toml::Value::Float(m(0.0) / q(0.0))),
        ("source.buoyancy", toml::Value::Float(f0 / q(0.0))),
    ]);
    let scene = case_text("plume_2d_quick.toml", &keys);
    let b_g = |z: f64| q(z) * q(z) / m(z) / (2.0 * pi).sqrt();
    let w_c = |z: f64| q(z) / (pi.sqrt() * b_g(z));
    let g_c = |z: f64| f0 / ((0.5 * pi).sqrt() * w_c(z) * b_g(z));
    let plume = |x: f64, z: f64| {
        let e = (-((x - xc) / b_g(z)).powi(2)).exp();
        if (x - xc).abs() < 3.0 * b_g(z) { (w_c(z) * e, g_c(z) * e, e) } else { (-0.005, 0.0, 0.0) }
    };
    let dir = test_dir("plume-mtt-source");
    write(&dir, 10, 1.0, &scene, dx, &lattice_2d(1.0, 1.5, dx, plume));
    let s = analyse(&dir, &AnalyseOptions { plots: false, ..Default::default() }).unwrap();
    assert!(rel(s.q0, q(0.0)) < 1e-9 && rel(s.m0, m(0.0)) < 1e-9, "the source's fluxes: {} {}", s.q0, s.m0);
    assert!(s.q_mtt_deviation < 0.02 && s.m_mtt_deviation < 0.02, "Q {} M {}", s.q_mtt_deviation, s.m_mtt_deviation);
    let (head, rows) = read_profiles(&dir.join("analysis"));
    let (iz, iq, im, if_) =
        (column(&head, "z"), column(&head, "Q_mtt"), column(&head, "M_mtt"), column(&head, "F_mtt"));
    for r in rows.iter().filter(|r| r[iz] > 0.0) {
        let z = r[iz];
        assert!(rel(r[iq], q(z)) < 1e-6 && rel(r[im], m(z)) < 1e-6 && rel(r[if_], f0) < 1e-9, "MTT at {z}: {r:?}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `validate --3d`'s w_c check on a Gaussian round plume whose b_1/2 grows linearly from z_v = -0.3 and
/// whose F is constant: w_c ~ (z - z_v)^(-1/3) passes about the half-width's origin z_h (= z_v here);
/// w_c constant with height (a line plume's law) fails; F stays constant in both.
#[test]
fn validate_round_checks_judge_a_plume_s_centreline_about_the_half_width_s_origin() {
    use plumesph::commands::validate::{Outcome, round_checks};
    let scene = round_scene("plume_3d_quick.toml");
    let (z_v, f0): (f64, f64) = (-0.3, 1e-3);
    let b_g = move |z: f64| 0.1 * (z - z_v);
    for (exponent, expect) in [(-1.0 / 3.0, Outcome::Pass), (0.0, Outcome::Fail)] {
        let w_c = move |z: f64| 0.5 * (z - z_v).powf(exponent);
        // F = w_c g'_c b_g^2 / 2 (no pi) for the same Gaussian width in w and b.
        let g_c = move |z: f64| 2.0 * f0 / (w_c(z) * b_g(z).powi(2));
        let particles = gaussian_round_flow(b_g, w_c, g_c);
        let dir = test_dir(&format!("plume3d-checks-{exponent:.2}"));
        write(&dir, 5, 0.5, &scene, ROUND_DX, &particles);
        let opts = AnalyseOptions { plots: false, fit_range: Some((0.05, 0.3)), from: Some(0.5), ..Default::default() };
        let s = analyse(&dir, &opts).unwrap();
        assert_eq!(s.kind, FlowKind::Plume);
        assert!(rel(s.virtual_origin_half, z_v) < 0.05, "b_1/2 origin {}", s.virtual_origin_half);
        let outcome = |start: &str| {
            round_checks("plume_3d", &s).into_iter().find(|c| c.quantity.starts_with(start)).unwrap().outcome
        };
        assert_eq!(outcome("w_c ~ (z - z_h)^n"), expect, "n {} about z_h", s.exponent_wc_half_origin);
        assert_eq!(outcome("F(z) constant"), Outcome::Pass, "F deviation {}", s.f_deviation);
        let _ = std::fs::remove_dir_all(&dir);
    }
}

/// A synthetic snapshot the solver can start from (`analyse --forces`): zero pressure and rates, a
/// tracer, and the counters of a run that injected nothing.
fn write_restartable(dir: &Path, step: u64, time: f64, scene: &str, dx: f64, particles: &[P]) {
    let (n, d) = (particles.len(), particles[0].x.len());
    let mut snap = synthetic_snapshot(step, time, scene, dx, particles, &vec![0.0; n]);
    for (name, components) in [("acceleration", d), ("density_rate", 1), ("tracer_rate", 1)] {
        snap.fields.push(Field { name: name.into(), components, data: vec![0.0; n * components] });
    }
    snap.counters = vec![("injected".into(), 0), ("removed".into(), 0), ("next_id".into(), n as u64)];
    write_snapshot(&dir.join(format!("snap_{step:08}.h5")), &snap).unwrap();
}

/// `analyse` of a run directory with the fit range `(z0, z1)`, the window from t = 0.5, with or without
/// `--forces`: the summary, profiles.csv's column names and its rows in that range.
fn analyse_range(dir: &Path, (z0, z1): (f64, f64), forces: bool) -> (Summary, Vec<String>, Vec<Vec<f64>>) {
    let opts =
        AnalyseOptions { plots: false, fit_range: Some((z0, z1)), from: Some(0.5), forces, ..Default::default() };
    let summary = analyse(dir, &opts).unwrap();
    let (head, rows) = read_profiles(&dir.join("analysis"));
    let iz = column(&head, "z");
    (summary, head, rows.into_iter().filter(|r| r[iz] >= z0 && r[iz] <= z1).collect())
}

/// `analyse --forces` over `(z0, z1)` on restartable lattice snapshots, one per entry of `frames`
/// (0.5 apart in time from t = 0.5): the summary, profiles.csv's column names and its rows in that
/// range (at least 5).
fn forces_over_snapshots(
    tag: &str,
    scene: &str,
    dx: f64,
    frames: &[Vec<P>],
    (z0, z1): (f64, f64),
) -> (Summary, Vec<String>, Vec<Vec<f64>>) {
    let dir = test_dir(tag);
    for (i, particles) in frames.iter().enumerate() {
        write_restartable(&dir, 5 * (i as u64 + 1), 0.5 * (i as f64 + 1.0), scene, dx, particles);
    }
    let (summary, head, bands) = analyse_range(&dir, (z0, z1), true);
    assert!(bands.len() >= 5, "{} bands", bands.len());
    let _ = std::fs::remove_dir_all(&dir);
    (summary, head, bands)
}

/// The same on one snapshot: profiles.csv's column names and its rows in the range.
fn forces_in_range(
    tag: &str,
    scene: &str,
    dx: f64,
    particles: &[P],
    range: (f64, f64),
) -> (Vec<String>, Vec<Vec<f64>>) {
    let (_, head, bands) = forces_over_snapshots(tag, scene, dx, &[particles.to_vec()], range);
    (head, bands)
}

/// dw/dr at r of w = amplitude (e^-(r/b)^2 - e0).
fn gaussian_slope(amplitude: f64, b: f64, r: f64) -> f64 {
    -2.0 * r / (b * b) * amplitude * (-(r / b).powi(2)).exp()
}

/// `analyse --forces` on a jet whose shear is known: w = A (e^-(r/b)^2 - e0), the same at every height,
/// on the cube's lattice at the scene's density (no pressure, no buoyancy). The eddy viscosity's force
/// on the jet region, summed over its particles by the solver's own rates pass, is the shear on the
/// region's surface r = R (the outer face of its last bin): per unit height, in the round no-pi
/// convention, 2 R nu dw/dr(R), with no axial stress. Morris's operator on a lattice gives it to
/// O((h/b)^2) = 4 % here: within 5 %, in every band clear of the cube's top and bottom (no neighbours
/// beyond them). At the scene's density the pressure is uniform, so the other forces are the reference
/// gravity's weight of the region's particles alone (the lattice's pressure sums cancel by symmetry):
/// to rounding.
#[test]
fn the_solver_s_eddy_viscous_force_on_the_jet_region_is_the_shear_at_its_edge() {
    let scene = round_scene("jet_3d_quick.toml");
    let case = Case::from_text(Path::new("jet_3d_quick.toml"), &scene).unwrap();
    let nu = case.effects.viscosity.unwrap();
    let (amplitude, b, e0): (f64, f64, f64) = (0.5, 0.08, 0.1);
    let particles = round_lattice(|r, _| (amplitude * ((-(r / b).powi(2)).exp() - e0), 0.0));
    let (head, bands) = forces_in_range("jet3d-forces", &scene, ROUND_DX, &particles, (0.1, 0.3));
    let (iz, iedge, iv, io) =
        (column(&head, "z"), column(&head, "edge"), column(&head, "viscous_force"), column(&head, "other_force"));
    let (g, dz) = (case.effects.body_force.as_ref().unwrap()[2], AnalyseOptions::default().band * ROUND_DX);
    for r in &bands {
        let radius = r[iedge];
        let expected = 2.0 * radius * nu * gaussian_slope(amplitude, b, radius);
        assert!(rel(r[iv], expected) < 0.05, "viscous force at {}: {} against {expected} (R = {radius})", r[iz], r[iv]);
        let band = (r[iz] - 0.5 * dz)..(r[iz] + 0.5 * dz);
        let inside = particles
            .iter()
            .filter(|p| band.contains(&p.x[2]) && ((p.x[0] - 0.2).powi(2) + (p.x[1] - 0.2).powi(2)).sqrt() < radius)
            .count();
        let weight = g * inside as f64 * ROUND_DX.powi(3) / (dz * std::f64::consts::PI);
        assert!(rel(r[io], weight) < 1e-6, "other forces at {}: {} against the weight {weight}", r[iz], r[io]);
    }
}

/// A pressure head rising with height everywhere, h = p/rho + g z = kappa z (the push a periodic box's
/// return flow feels): no excess inside the jet (M_pressure 0), and the ambient gradient takes
/// kappa x the integral of the jet region's area (R^2 round without pi, R the region's edge) over the
/// fit range from the jet, to rounding.
#[test]
fn a_head_rising_with_height_pushes_the_jet_region_down() {
    let scene = round_scene("jet_3d_quick.toml");
    let case = Case::from_text(Path::new("jet_3d_quick.toml"), &scene).unwrap();
    let g = -case.effects.body_force.as_ref().unwrap()[2];
    let (z_v, kappa): (f64, f64) = (-0.3, 0.01);
    let b_g = |z: f64| 0.1 * (z - z_v);
    let particles = gaussian_round_flow(b_g, |z| 0.06 / (z - z_v), |_| 0.0);
    let pressure: Vec<f64> = particles.iter().map(|p| (kappa - g) * p.x[2]).collect();
    let dir = test_dir("jet3d-ambient-gradient");
    write_with_pressure(&dir, 5, 0.5, &scene, ROUND_DX, &particles, &pressure);
    let (s, head, bands) = analyse_range(&dir, (0.05, 0.3), false);
    let (iz, iedge, ip) = (column(&head, "z"), column(&head, "edge"), column(&head, "M_pressure"));
    assert!(bands.len() >= 5, "{} bands", bands.len());
    for r in &bands {
        assert!(r[ip].abs() < 1e-9 * s.m_mean, "M_pressure at {}: {}", r[iz], r[ip]);
    }
    let expected: f64 = bands
        .windows(2)
        .map(|p| 0.5 * (p[0][iedge].powi(2) + p[1][iedge].powi(2)) * kappa * (p[1][iz] - p[0][iz]))
        .sum::<f64>()
        / s.m_mean;
    assert!(rel(s.m_ambient_gradient_loss, expected) < 1e-6, "{} against {expected}", s.m_ambient_gradient_loss);
    let _ = std::fs::remove_dir_all(&dir);
}

/// The planar twin of the test above: w = A (e^-(x/b)^2 - e0) about the source's axis, the same at
/// every height, on a 2-D lattice (no base, no inflow). The eddy viscosity's force on the jet region
/// |x| < R per unit height and depth is the shear on both its faces, 2 nu(z) dw/dx(R), within
/// Morris's O((h/b)^2) = 3 % here (5 % allowed).
#[test]
fn the_solver_s_eddy_viscous_force_on_a_planar_jet_region_is_the_shear_at_both_its_edges() {
    let dx = 0.01;
    let scene = case_text("jet_2d.toml", &old_box(dx, 0.5));
    let (amplitude, b, e0): (f64, f64, f64) = (0.5, 0.08, 0.1);
    let (nx, nz) = ((1.0 / dx).round() as usize, (0.5 / dx).round() as usize);
    let mut particles = Vec::with_capacity(nx * nz);
    for i in 0..nx {
        let x = (i as f64 + 0.5) * dx;
        let w = amplitude * ((-((x - 0.5) / b).powi(2)).exp() - e0);
        for j in 0..nz {
            particles.push(P { x: vec![x, (j as f64 + 0.5) * dx], u: vec![0.0, w], b: 0.0, c: 0.0, kind: 0 });
        }
    }
    let case = Case::from_text(Path::new("jet_2d.toml"), &scene).unwrap();
    let nu =
        |z: f64| case.effects.viscosity.unwrap() * case.effects.eddy_profile.map_or(1.0, |p| p.factor(z + case.lo[1]));
    let (head, bands) = forces_in_range("jet2d-forces", &scene, dx, &particles, (0.1, 0.35));
    let (iz, iedge, iv) = (column(&head, "z"), column(&head, "edge"), column(&head, "viscous_force"));
    for r in &bands {
        let (z, radius) = (r[iz], r[iedge]);
        let expected = 2.0 * nu(z) * gaussian_slope(amplitude, b, radius);
        assert!(rel(r[iv], expected) < 0.05, "viscous force at {}: {} against {expected} (R = {radius})", r[iz], r[iv]);
    }
}

/// The round jet scene with the seed's artificial viscosity (its anti-penetration part, beta = 1).
fn round_scene_with_artificial_viscosity() -> String {
    let mut table = toml::value::Table::new();
    table.insert("alpha".into(), 0.0.into());
    table.insert("beta".into(), 1.0.into());
    let scene = round_scene("jet_3d_quick.toml");
    override_key(&scene, "effects.artificial_viscosity", toml::Value::Table(table)).unwrap()
}

/// The lattice jet w = A(z) (e^-(r/b)^2 - e0) of the tests above, b = 0.08, e0 = 0.1.
fn lattice_jet(amplitude: impl Fn(f64) -> f64) -> Vec<P> {
    let (b, e0) = (0.08, 0.1);
    round_lattice(|r, z| (amplitude(z) * ((-(r / b).powi(2)).exp() - e0), 0.0))
}

/// `analyse --forces` splits the solver's forces by term: on the same lattice jet at twice the
/// amplitude, the eddy viscosity's force on the jet region doubles (Morris's operator is linear in
/// u), the artificial viscosity's quadruples (with alpha = 0 Monaghan's Pi is beta mu^2, mu linear in
/// u_ij . r_ij and the approaching pairs the same) and the others (the reference gravity's weight
/// here) stay: each to rounding, in every band.
#[test]
fn the_artificial_viscosity_s_force_is_quadratic_in_the_flow_and_the_eddy_viscosity_s_linear() {
    let scene = round_scene_with_artificial_viscosity();
    let terms = |tag: &str, a: f64| {
        let (head, bands) = forces_in_range(tag, &scene, ROUND_DX, &lattice_jet(|_| a), (0.1, 0.3));
        let pick = |name: &str| -> Vec<f64> { bands.iter().map(|r| r[column(&head, name)]).collect() };
        (pick("viscous_force"), pick("artificial_force"), pick("other_force"))
    };
    let (v1, a1, o1) = terms("jet3d-av-1", 0.5);
    let (v2, a2, o2) = terms("jet3d-av-2", 1.0);
    for j in 0..v1.len() {
        assert!(a1[j].abs() > 1e-3 * v1[j].abs(), "band {j}: artificial {} against viscous {}", a1[j], v1[j]);
        assert!(rel(v2[j], 2.0 * v1[j]) < 1e-6, "band {j}: viscous {} at 2A against {} at A", v2[j], v1[j]);
        assert!(rel(a2[j], 4.0 * a1[j]) < 1e-6, "band {j}: artificial {} at 2A against {} at A", a2[j], a1[j]);
        assert!(rel(o2[j], o1[j]) < 1e-6, "band {j}: other {} at 2A against {} at A", o2[j], o1[j]);
    }
}

/// M_force_residual and its standard error on two snapshots of the lattice jet whose amplitudes
/// change with height in opposite senses, A1 = 0.5 (1 + z/0.4) and A2 = 1 - z/0.8 (the same edge in
/// each and in their mean, where e^-(r/b)^2 = e0): each snapshot's residual is the one its own
/// analysis gives (that M_force_residual times its own M_mean), the pair's M_force_residual their
/// mean and its standard error half their difference (n = 2), over the pair's M_mean: to rounding.
#[test]
fn the_force_residual_s_standard_error_is_the_snapshots_spread() {
    let scene = round_scene_with_artificial_viscosity();
    let range = (0.1, 0.3);
    let frames = [lattice_jet(|z| 0.5 * (1.0 + z / 0.4)), lattice_jet(|z| 1.0 - z / 0.8)];
    let (pair, ..) = forces_over_snapshots("jet3d-force-residual", &scene, ROUND_DX, &frames, range);
    let alone = |i: usize| {
        let (s, ..) =
            forces_over_snapshots(&format!("jet3d-force-residual-{i}"), &scene, ROUND_DX, &frames[i..=i], range);
        s.m_force_residual * s.m_mean
    };
    let (g1, g2) = (alone(0), alone(1));
    let mean = 0.5 * (g1 + g2) / pair.m_mean;
    assert!(
        rel(pair.m_force_residual, mean) < 1e-6,
        "residual {} against the snapshots' mean {mean}",
        pair.m_force_residual
    );
    let expected = 0.5 * (g1 - g2).abs() / pair.m_mean;
    assert!(expected > 0.01, "the snapshots' residuals {g1} and {g2} differ by {expected} of M_mean");
    assert!(
        rel(pair.m_force_residual_error, expected) < 1e-6,
        "standard error {} against {expected}",
        pair.m_force_residual_error
    );
}
