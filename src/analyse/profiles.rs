//! Time-averaged profiles: fluid particles binned by height above the source and horizontal distance
//! from the source axis; per bin the volume-weighted sums of w, w^2, w b and the tracer, and from them
//! the horizontally integrated fluxes and the widths of each height band.
//!
//! Conventions (REFERENCE.md, top-hat, no pi): planar fluxes per unit length, Q = integral of w dx over
//! the full width; round fluxes Q = (1/pi) integral of w dA, so that a top-hat of radius b has Q = b^2 w.
//! The integral runs from the axis out to where the mean w of a radial bin first drops to zero or
//! below: the periodic box has a return flow outside the jet, and including it would cancel part of Q.
//!
//! The integral over the band is the particle sum: integral of w dA = sum of V w / (dz snapshots),
//! with V = m/rho the particle volume. On a lattice this is the midpoint rule in both directions
//! (accurate to far below 0.1 % for a profile resolved by a few dx); the alternative, a bin's mean
//! times its area, errs by the lattice-count error of each annulus (about 2 % for a round jet of
//! b = 5 dx), and needs full bins.
//!
//! Three full-width diagnostics (the return flow included) say whether a run is steady and where the
//! jet's momentum goes: the net volume flux (Q0 in a steady state, as fluid leaves only at the top), the
//! total momentum flux, and the vertical momentum budget B = integral of (w^2 + p/rho + g z) dA, which
//! is constant with height in a steady jet in a periodic box (no walls to take momentum; g the
//! reference gravity whose hydrostatic pressure p/rho + g z cancels).

use crate::output::Snapshot;
use crate::scene::Case;
use crate::step::FLUID;
use anyhow::{Result, anyhow, ensure};

/// How particles map to bins: the source axis, the periodic images, the bin sizes.
pub(crate) struct Geometry {
    pub dimension: usize,
    /// Height of the source (the top of the base, domain.min of the vertical axis).
    pub z_source: f64,
    /// Domain height above the source.
    pub height: f64,
    /// The reference gravity (minus the body force's vertical component).
    pub gravity: f64,
    /// Horizontal coordinates of the source axis.
    pub centre: Vec<f64>,
    /// Period of each horizontal axis, where periodic.
    pub period: Vec<Option<f64>>,
    /// Horizontal extent of the domain per axis (for pictures).
    pub span: Vec<(f64, f64)>,
    pub dx: f64,
    pub dz: f64,
    pub dr: f64,
    pub nz: usize,
    pub nr: usize,
}

/// One fluid particle, in the coordinates the analysis uses.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Sample {
    /// Height above the source.
    pub z: f64,
    /// Horizontal offsets from the axis (nearest periodic image); y = 0 in 2-D.
    pub x: f64,
    pub y: f64,
    /// Horizontal distance from the axis.
    pub r: f64,
    pub w: f64,
    /// Horizontal velocity along x and y (v = 0 in 2-D): with x, y, the radial velocity.
    pub u: f64,
    pub v: f64,
    pub speed: f64,
    /// m/rho.
    pub volume: f64,
    /// Buoyancy relative to the ambient (0 without the field).
    pub b: f64,
    /// Tracer (0 without the field).
    pub c: f64,
    /// p/rho + g z: the pressure head above the reference gravity's hydrostatic one.
    pub head: f64,
}

/// The fluid of one snapshot.
pub(crate) struct Frame {
    pub time: f64,
    pub step: u64,
    pub samples: Vec<Sample>,
    pub has_buoyancy: bool,
    pub has_tracer: bool,
}

impl Geometry {
    pub fn new(case: &Case, band: f64, radial_bin: f64) -> Geometry {
        let d = case.dimension;
        let v = d - 1;
        let src = case.source.as_ref().expect("a source");
        let dz = band * case.dx;
        let dr = radial_bin * case.dx;
        let height = case.hi[v] - case.lo[v];
        let period: Vec<Option<f64>> = (0..v).map(|k| case.periodic[k].then(|| case.hi[k] - case.lo[k])).collect();
        // Farthest horizontal distance from the axis any particle can have (the box corner).
        let reach: f64 = (0..v)
            .map(|k| {
                let far = match period[k] {
                    Some(p) => 0.5 * p,
                    None => (src.centre[k] - case.lo[k]).max(case.hi[k] - src.centre[k]),
                };
                far * far
            })
            .sum::<f64>()
            .sqrt();
        Geometry {
            dimension: d,
            z_source: case.lo[v],
            height,
            gravity: -case.effects.body_force.as_ref().map_or(0.0, |g| g[v]),
            centre: src.centre.clone(),
            period,
            span: (0..v).map(|k| (case.lo[k], case.hi[k])).collect(),
            dx: case.dx,
            dz,
            dr,
            nz: (height / dz).ceil() as usize,
            nr: (reach / dr).ceil() as usize + 1,
        }
    }

    /// A position's height above the source and its horizontal offsets (x, y) from the axis (y = 0
    /// planar), across the periodic seam where the box is periodic.
    pub fn offsets(&self, p: &[f64]) -> (f64, f64, f64) {
        let d = self.dimension;
        let x = self.offset(0, p[0]);
        let y = if d == 3 { self.offset(1, p[1]) } else { 0.0 };
        (p[d - 1] - self.z_source, x, y)
    }

    /// The (band, radial bin) of a sample at height z above the source and distance r from the axis.
    pub fn bin_of(&self, z: f64, r: f64) -> Option<(usize, usize)> {
        bin_index(z, r, self.dz, self.dr, self.nz, self.nr)
    }

    /// Offset from the axis along horizontal axis k, to the nearest periodic image.
    fn offset(&self, k: usize, x: f64) -> f64 {
        let d = x - self.centre[k];
        match self.period[k] {
            Some(p) => d - p * (d / p).round(),
            None => d,
        }
    }

    /// The fluid particles of a snapshot.
    pub fn frame(&self, snap: &Snapshot) -> Result<Frame> {
        let d = self.dimension;
        ensure!(snap.dimension == d, "a {}-D snapshot in a {d}-D run", snap.dimension);
        let field = |name: &str| snap.field(name).ok_or_else(|| anyhow!("the snapshot has no `{name}` field"));
        let (pos, vel) = (&field("position")?.data, &field("velocity")?.data);
        let (rho, mass) = (&field("density")?.data, &field("mass")?.data);
        let pressure = &field("pressure")?.data;
        let b = snap.field("buoyancy").map(|f| &f.data);
        let c = snap.field("tracer").map(|f| &f.data);
        // A non-finite value would turn every average it enters into NaN without a word.
        let fields = [("position", Some(pos)), ("velocity", Some(vel)), ("density", Some(rho)), ("mass", Some(mass))];
        for (name, data) in fields.into_iter().chain([("pressure", Some(pressure)), ("buoyancy", b), ("tracer", c)]) {
            if let Some(x) = data.and_then(|d| d.iter().find(|x| !x.is_finite())) {
                anyhow::bail!(
                    "its `{name}` field holds {x}: the snapshot is not usable; analyse a window before it (--to)"
                );
            }
        }
        let mut samples = Vec::with_capacity(snap.len());
        for i in (0..snap.len()).filter(|&i| snap.kind[i] == FLUID) {
            let p = &pos[i * d..(i + 1) * d];
            let u = &vel[i * d..(i + 1) * d];
            let (z, x, y) = self.offsets(p);
            samples.push(Sample {
                z,
                x,
                y,
                r: (x * x + y * y).sqrt(),
                w: u[d - 1],
                u: u[0],
                v: if d == 3 { u[1] } else { 0.0 },
                speed: u.iter().map(|v| v * v).sum::<f64>().sqrt(),
                volume: mass[i] / rho[i],
                b: b.map_or(0.0, |b| b[i]),
                c: c.map_or(0.0, |c| c[i]),
                head: pressure[i] / rho[i] + self.gravity * (p[d - 1] - self.z_source),
            });
        }
        Ok(Frame { time: snap.time, step: snap.step, samples, has_buoyancy: b.is_some(), has_tracer: c.is_some() })
    }
}

/// Volume-weighted sums per bin: V, V w, V w^2, V w b, V b, V c, V w c, particle count, V head,
/// V u_r w (u_r the outward radial velocity), V r, V u_r, V u_r^2.
const SUMS: usize = 13;

/// The number of radial bins inside a jet region's `edge` radius (a whole number of bins dr wide);
/// None where a band has no jet (NaN).
pub(crate) fn edge_bins(edge: f64, dr: f64) -> Option<usize> {
    edge.is_finite().then(|| (edge / dr).round() as usize)
}

/// The (band, radial bin) of height z and radius r in bins dz by dr, nz by nr; None outside (or NaN).
fn bin_index(z: f64, r: f64, dz: f64, dr: f64, nz: usize, nr: usize) -> Option<(usize, usize)> {
    if z.is_nan() || z < 0.0 {
        return None;
    }
    let (j, k) = ((z / dz) as usize, (r / dr) as usize);
    (j < nz && k < nr).then_some((j, k))
}

pub(crate) struct Bins {
    pub nz: usize,
    pub nr: usize,
    pub dz: f64,
    pub dr: f64,
    dimension: usize,
    /// Snapshots added.
    frames: usize,
    sums: Vec<[f64; SUMS]>,
}

/// One snapshot's forces on the jet region and its momentum flux, per band (per unit height, the
/// fluxes' convention).
#[derive(Clone, Debug, Default)]
pub struct FrameForces {
    pub force: Vec<f64>,
    pub m: Vec<f64>,
}

/// Horizontally integrated profiles against height above the source (band centres). NaN where a band
/// has no jet (no fluid on the axis, or the mean w on the axis is not upward).
#[derive(Clone, Debug, Default)]
pub struct Profiles {
    pub z: Vec<f64>,
    /// Volume flux integral of w dA.
    pub q: Vec<f64>,
    /// Momentum flux integral of w^2 dA (mean of w^2: includes the fluctuations).
    pub m: Vec<f64>,
    /// Buoyancy flux integral of w b dA.
    pub f: Vec<f64>,
    /// Tracer flux integral of w c dA.
    pub c: Vec<f64>,
    /// Centreline velocity: the mean w of the innermost radial bin.
    pub w_c: Vec<f64>,
    /// Velocity half-width: distance from the axis where the mean w falls to w_c/2.
    pub b_half: Vec<f64>,
    /// Top-hat width: round Q/M^(1/2) (a radius), planar Q^2/M (the full width).
    pub b_top_hat: Vec<f64>,
    /// Top-hat velocity M/Q.
    pub w_top_hat: Vec<f64>,
    /// Outer edge of the integration (where the mean w first drops to zero).
    pub edge: Vec<f64>,
    /// Gaussian definition: the profile w_c exp(-(r/b_g)^2) with the measured w_c and half-width,
    /// b_g = b_1/2/(ln 2)^(1/2), and its fluxes (planar full width: Q_g = pi^(1/2) w_c b_g, M_g =
    /// (pi/2)^(1/2) w_c^2 b_g; round, no pi: Q_g = w_c b_g^2, M_g = w_c^2 b_g^2/2). They see the jet's
    /// core only, not a slow co-flow around it (a box's circulation), which the integrals include.
    pub b_gauss: Vec<f64>,
    pub q_gauss: Vec<f64>,
    pub m_gauss: Vec<f64>,
    /// Centreline buoyancy and tracer.
    pub b_c: Vec<f64>,
    pub c_c: Vec<f64>,
    /// The jet's pressure excess over its ambient: the integral over the jet (out to `edge`) of
    /// (p - p_a)/rho dA, p_a/rho the band's ambient pressure head (the mean beyond twice the edge, or
    /// beyond the edge where the band ends first). M + m_pressure is the jet's flow force, which is
    /// what a steady jet carries where its pressure departs from the ambient's (near the source, or
    /// where entrainment lowers it); far from the source the boundary-layer jet has m_pressure = 0.
    pub m_pressure: Vec<f64>,
    /// That ambient head, p_a/rho + g z per band: where it changes with height the box's return flow
    /// is driven by a pressure gradient, which acts on the jet region too.
    pub ambient_head: Vec<f64>,
    /// The pressure force on the jet region per unit height ([`Bins::profiles`]): minus the integral
    /// of dh/dz over it, the ambient's gradient and the flanks' pressure included.
    pub pressure_force: Vec<f64>,
    /// The buoyancy force on the jet per unit height: the integral of b dA over the jet (out to
    /// `edge`), the source of the jet region's momentum budget (analyse::budget).
    pub buoyancy_force: Vec<f64>,
    /// The eddy-viscous shear force on the jet region per unit height on its outer face, `edge`
    /// (analyse::budget; negative where the return flow drags it down). Filled by `analyse`; empty
    /// from [`Bins::profiles`] alone.
    pub edge_shear: Vec<f64>,
    /// The vertical momentum carried out through that face per unit height by the radial flow, minus
    /// perimeter x mean(u_r w) there: mostly the resolved turbulence's u_r'w' (the mean w is near zero
    /// at the face), with the mean inflow's u_r w. Filled by `analyse`.
    pub edge_advection: Vec<f64>,
    /// The solver's own forces on the jet region per unit height (analyse::forces, `--forces`; NaN
    /// without): the eddy viscosity's, the artificial viscosity's and all the others' (pressure, body
    /// force, buoyancy).
    pub viscous_force: Vec<f64>,
    pub artificial_force: Vec<f64>,
    pub other_force: Vec<f64>,
    /// Per snapshot (`--forces`), per band: the solver's whole force on the jet region and the region's
    /// M in that snapshot alone, for the force residual's spread over the snapshots (`budget`).
    pub force_frames: Vec<FrameForces>,
    /// The momentum flux of the mean flow, the integral of <w>^2 dA over the jet: M less the resolved
    /// fluctuations' integral of <w'^2> dA.
    pub m_mean_flow: Vec<f64>,
    /// The resolved fluctuations' lateral normal stress, the integral of <u_r'^2> dA over the jet. A
    /// boundary-layer jet's mean lateral momentum equation, integrated across, gives p - p_a =
    /// -rho <u_r'^2> (Hussein, Capp & George 1994, J. Fluid Mech. 258, 31, their momentum integral),
    /// so a jet whose pressure is the turbulence's has M_pressure = -lateral_stress.
    pub lateral_stress: Vec<f64>,
    /// Full width, return flow included: the net volume flux, the momentum flux and the vertical
    /// momentum budget integral of (w^2 + p/rho + g z) dA.
    pub q_net: Vec<f64>,
    pub m_total: Vec<f64>,
    pub budget: Vec<f64>,
    /// Particle samples in the band, over all snapshots averaged.
    pub samples: Vec<f64>,
    /// The jet-centred average (analyse::meander): the half-width and centreline velocity of the
    /// profile averaged about each snapshot's own centre, and the rms distance of that centre from the
    /// source axis (the sway). Filled by `analyse`; empty from [`Bins::profiles`] alone.
    pub b_half_centred: Vec<f64>,
    pub w_c_centred: Vec<f64>,
    pub sway: Vec<f64>,
    /// The top-hat MTT equations integrated from the source's own Q0, M0, F0 with the scene's alpha
    /// (`theory::mtt_from_source`; NaN above a stratified plume's rise height). Filled by `analyse`.
    pub q_mtt: Vec<f64>,
    pub m_mtt: Vec<f64>,
    pub f_mtt: Vec<f64>,
}

/// The mean vertical velocity per (height band, radial bin), about the source axis and about each
/// snapshot's own centre (analyse::meander), one row per bin: the profiles' shape, for self-similarity.
#[derive(Clone, Debug, Default)]
pub struct Radial {
    /// Radial bins per band: row j * per_band + k is bin k of band j.
    pub per_band: usize,
    pub z: Vec<f64>,
    pub r: Vec<f64>,
    pub w: Vec<f64>,
    pub w_centred: Vec<f64>,
}

impl Radial {
    pub(crate) fn new(mean: &Bins, centred: &Bins) -> Radial {
        let mut out = Radial { per_band: mean.nr, ..Radial::default() };
        for j in 0..mean.nz {
            out.w.extend(mean.radial_w(j));
            out.w_centred.extend(centred.radial_w(j));
            for k in 0..mean.nr {
                out.z.push(mean.z(j));
                out.r.push(mean.r(k));
            }
        }
        out
    }
}

impl Bins {
    pub fn new(g: &Geometry) -> Bins {
        Bins {
            nz: g.nz,
            nr: g.nr,
            dz: g.dz,
            dr: g.dr,
            dimension: g.dimension,
            frames: 0,
            sums: vec![[0.0; SUMS]; g.nz * g.nr],
        }
    }

    pub fn add(&mut self, frame: &Frame) {
        self.add_samples(&frame.samples);
    }

    /// Adds one snapshot's fluid particles.
    pub fn add_samples(&mut self, samples: &[Sample]) {
        self.frames += 1;
        for s in samples {
            let Some((j, k)) = bin_index(s.z, s.r, self.dz, self.dr, self.nz, self.nr) else { continue };
            let v = s.volume;
            let u_r = if s.r > 0.0 { (s.u * s.x + s.v * s.y) / s.r } else { 0.0 };
            let acc = &mut self.sums[j * self.nr + k];
            let terms = [
                v,
                v * s.w,
                v * s.w * s.w,
                v * s.w * s.b,
                v * s.b,
                v * s.c,
                v * s.w * s.c,
                1.0,
                v * s.head,
                v * u_r * s.w,
                v * s.r,
                v * u_r,
                v * u_r * u_r,
            ];
            for (a, x) in acc.iter_mut().zip(terms) {
                *a += x;
            }
        }
    }

    /// Centre height of band j and centre radius of radial bin k.
    pub fn z(&self, j: usize) -> f64 {
        (j as f64 + 0.5) * self.dz
    }

    pub fn r(&self, k: usize) -> f64 {
        (k as f64 + 0.5) * self.dr
    }

    /// Mean w of each radial bin of band j (NaN where a bin is empty).
    pub fn radial_w(&self, j: usize) -> Vec<f64> {
        self.radial_mean(j, 1)
    }

    /// Mean u_r w of each radial bin of band j (NaN where a bin is empty): the radial flux of vertical
    /// momentum, the resolved fluctuations' correlation included.
    pub fn radial_ur_w(&self, j: usize) -> Vec<f64> {
        self.radial_mean(j, 9)
    }

    /// Mean radius of each radial bin's fluid (NaN where empty): where its means apply, which on a
    /// lattice can lie a good part of a bin from its centre.
    pub fn radial_r(&self, j: usize) -> Vec<f64> {
        self.radial_mean(j, 10)
    }

    fn radial_mean(&self, j: usize, q: usize) -> Vec<f64> {
        let row = &self.sums[j * self.nr..(j + 1) * self.nr];
        row.iter().map(|b| if b[0] > 0.0 { b[q] / b[0] } else { f64::NAN }).collect()
    }

    /// The tracer volume (sum of V c) of bin (j, k), summed over the snapshots averaged.
    pub fn tracer_volume(&self, j: usize, k: usize) -> f64 {
        self.sums[j * self.nr + k][5]
    }

    pub fn profiles(&self) -> Profiles {
        let mut p = Profiles::default();
        // Sum of V q over a band -> integral of q dA: over the band thickness and the snapshots, and
        // over pi in the round no-pi convention.
        let pi = if self.dimension == 2 { 1.0 } else { std::f64::consts::PI };
        let per_area = 1.0 / (self.dz * self.frames.max(1) as f64 * pi);
        for j in 0..self.nz {
            let row = &self.sums[j * self.nr..(j + 1) * self.nr];
            let mean = |k: usize, q: usize| if row[k][0] > 0.0 { row[k][q] / row[k][0] } else { f64::NAN };
            let w_c = mean(0, 1);
            let (mut q, mut m, mut f, mut c, mut g) = (0.0, 0.0, 0.0, 0.0, 0.0);
            let (mut m_mean_flow, mut lateral_stress) = (0.0, 0.0);
            let mut edge = self.nr;
            let mut b_half = f64::NAN;
            if w_c > 0.0 {
                let mut previous = (self.r(0), w_c);
                for (k, bin) in row.iter().enumerate() {
                    if bin[0] <= 0.0 {
                        continue; // an empty bin (few particles near a round axis): no information
                    }
                    let w = bin[1] / bin[0];
                    if b_half.is_nan() && k > 0 && w <= 0.5 * w_c {
                        // Linear interpolation between bin centres.
                        let (r0, w0) = previous;
                        b_half = r0 + (w0 - 0.5 * w_c) / (w0 - w) * (self.r(k) - r0);
                    }
                    if w <= 0.0 {
                        edge = k;
                        break;
                    }
                    q += bin[1] * per_area;
                    m += bin[2] * per_area;
                    f += bin[3] * per_area;
                    c += bin[6] * per_area;
                    g += bin[4] * per_area;
                    m_mean_flow += bin[1] * w * per_area;
                    lateral_stress += (bin[12] - bin[11] * bin[11] / bin[0]) * per_area;
                    previous = (self.r(k), w);
                }
            } else {
                (q, m, f, c, g) = (f64::NAN, f64::NAN, f64::NAN, f64::NAN, f64::NAN);
                (m_mean_flow, lateral_stress) = (f64::NAN, f64::NAN);
            }
            let b_top_hat = if self.dimension == 2 { q * q / m } else { q / m.sqrt() };
            p.z.push(self.z(j));
            p.q.push(q);
            p.m.push(m);
            p.f.push(f);
            p.c.push(c);
            p.w_c.push(w_c);
            p.b_half.push(b_half);
            p.b_top_hat.push(b_top_hat);
            p.w_top_hat.push(m / q);
            p.edge.push(if w_c > 0.0 { edge as f64 * self.dr } else { f64::NAN });
            let b_g = b_half / std::f64::consts::LN_2.sqrt();
            let (q_g, m_g) = if self.dimension == 2 {
                (std::f64::consts::PI.sqrt() * w_c * b_g, std::f64::consts::FRAC_PI_2.sqrt() * w_c * w_c * b_g)
            } else {
                (w_c * b_g * b_g, 0.5 * w_c * w_c * b_g * b_g)
            };
            p.b_gauss.push(b_g);
            p.q_gauss.push(q_g);
            p.m_gauss.push(m_g);
            p.b_c.push(mean(0, 4));
            p.c_c.push(mean(0, 5));
            p.buoyancy_force.push(g);
            p.m_mean_flow.push(m_mean_flow);
            p.lateral_stress.push(lateral_stress);
            let (excess, ambient) = if w_c > 0.0 { pressure_excess(row, edge) } else { (f64::NAN, f64::NAN) };
            p.m_pressure.push(excess * per_area);
            p.ambient_head.push(ambient);
            let total = |q: usize| row.iter().map(|s| s[q]).sum::<f64>() * per_area;
            p.q_net.push(total(1));
            p.m_total.push(total(2));
            p.budget.push(total(2) + total(8));
            p.samples.push(total(7) / per_area);
        }
        p.pressure_force = self.pressure_force(&p.edge, per_area);
        p
    }

    /// Per band, the pressure force on the jet region per unit height, minus the integral over it of
    /// dh/dz dA, h = p/rho + g z the head (so the reference gravity is in it): each bin inside the
    /// edge weighs the change of its mean head between the bands either side (one side at the ends)
    /// by its own area. This is the whole of it: the ambient's gradient and the pressure on the
    /// flanks where the region widens as well as the change of M_pressure. NaN where a band has no jet;
    /// a bin whose neighbour holds no fluid differences one-sided (and none either side: left out, a
    /// sliver on a round axis).
    fn pressure_force(&self, edge: &[f64], per_area: f64) -> Vec<f64> {
        let head = |j: usize, k: usize| {
            let bin = &self.sums[j * self.nr + k];
            if bin[0] > 0.0 { bin[8] / bin[0] } else { f64::NAN }
        };
        (0..self.nz)
            .map(|j| {
                if !edge[j].is_finite() {
                    return f64::NAN;
                }
                let inside = edge_bins(edge[j], self.dr).map_or(0, |n| n.min(self.nr));
                let gradient = |k: usize| {
                    let side = |at: Option<usize>| at.map(|a| (a, head(a, k))).filter(|(_, h)| h.is_finite());
                    let below = side(j.checked_sub(1)).unwrap_or((j, head(j, k)));
                    let above = side((j + 1 < self.nz).then_some(j + 1)).unwrap_or((j, head(j, k)));
                    let span = (above.0 - below.0) as f64 * self.dz;
                    if span > 0.0 { (above.1 - below.1) / span } else { 0.0 }
                };
                -(0..inside)
                    .filter(|&k| self.sums[j * self.nr + k][0] > 0.0)
                    .map(|k| self.sums[j * self.nr + k][0] * per_area * gradient(k))
                    .sum::<f64>()
            })
            .collect()
    }
}

/// Sum of V (head - ambient head) over the bins inside `edge`, and the ambient head, the volume-weighted
/// mean over the bins beyond twice the edge (beyond the edge where no fluid lies that far out); NaN
/// where the band has no fluid beyond the edge to take the ambient from.
fn pressure_excess(row: &[[f64; SUMS]], edge: usize) -> (f64, f64) {
    let outer = |from: usize| {
        let bins = row.get(from..).unwrap_or(&[]);
        let volume: f64 = bins.iter().map(|b| b[0]).sum();
        (volume > 0.0).then(|| bins.iter().map(|b| b[8]).sum::<f64>() / volume)
    };
    let Some(ambient) = outer(2 * edge).or_else(|| outer(edge)) else { return (f64::NAN, f64::NAN) };
    (row[..edge.min(row.len())].iter().map(|b| b[8] - ambient * b[0]).sum(), ambient)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Two snapshots of a planar band: bins 0 and 1 (r < 0.2) hold the jet, w = w_k +- dw and u =
    /// +-du in turn (one particle a bin a snapshot, on the x > 0 side, so u_r = u), bin 2 the return flow.
    #[test]
    fn the_mean_flow_and_the_fluctuations_split_the_momentum_flux() {
        let (dz, dr, volume, dw, du) = (0.1, 0.1, 0.01, 0.2, 0.3);
        let mut bins = Bins { nz: 1, nr: 4, dz, dr, dimension: 2, frames: 0, sums: vec![[0.0; SUMS]; 4] };
        let at = |k: usize, w: f64, u: f64| {
            let x = (k as f64 + 0.5) * dr;
            Sample { z: 0.5 * dz, x, r: x, w, u, volume, ..Sample::default() }
        };
        for sign in [1.0, -1.0] {
            bins.add_samples(&[
                at(0, 1.0 + sign * dw, sign * du),
                at(1, 0.5 + sign * dw, -sign * du),
                at(2, -0.1, 0.0),
            ]);
        }
        let p = bins.profiles();
        // Each bin inside the edge has the area 2 V / (2 dz) = V / dz.
        let area = volume / dz;
        assert_eq!(p.edge[0], 2.0 * dr);
        let mean_flow = area * (1.0f64.powi(2) + 0.5f64.powi(2));
        assert!((p.m_mean_flow[0] - mean_flow).abs() < 1e-12, "{} against {mean_flow}", p.m_mean_flow[0]);
        assert!((p.m[0] - p.m_mean_flow[0] - 2.0 * area * dw * dw).abs() < 1e-12, "M less the mean flow's");
        assert!((p.lateral_stress[0] - 2.0 * area * du * du).abs() < 1e-12, "{}", p.lateral_stress[0]);
    }
}
