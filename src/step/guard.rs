//! The step guard, written once for both backends: after every step each backend reduces its
//! particles to a [`Reduction`] (the CPU in `cpu::control`, the GPU in shaders/control.wgsl), and
//! [`check`] turns it into the next time step or the [`BlowUp`] that stops the run.

use crate::scene::{Case, DtLimit, Num};

pub use crate::scene::MAX_DENSITY_DEVIATION;

/// What the step guard found: a non-finite value, a particle outside the domain, a density so far
/// from rho0 that the flow is no longer weakly compressible (c0 too low for it), or (GPU) more
/// particles than the buffers hold.
#[derive(Debug, Clone)]
pub struct BlowUp {
    pub quantity: &'static str,
    pub particle_id: u64,
    pub detail: String,
}

impl std::fmt::Display for BlowUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "particle {} has {} {}", self.particle_id, self.quantity, self.detail)
    }
}

/// Which particle the guard asks a backend about.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Locate {
    /// The particle in this slot of the backend's arrays.
    Slot(usize),
    /// The fluid particle farthest from rho0 (a backend that did not keep its slot searches for it).
    LargestDensityDeviation,
}

/// A particle the guard names, as the backend looked it up: its id, position and density.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Particle {
    pub id: u64,
    pub position: Vec<f64>,
    pub density: f64,
}

/// Which value of a particle is not finite, when the backend can tell (the CPU can; the GPU's
/// reduction keeps only the slot).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NonFinite {
    Position,
    Density,
    Velocity,
    Acceleration,
    Unknown,
}

/// One step's reduction over the particles.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reduction {
    /// Largest |u|^2 and |a|^2 of the particles that move (fluid, inflow, outlet), and largest density.
    pub max_speed_sq: f64,
    pub max_accel_sq: f64,
    pub max_density: f64,
    /// Largest |rho/rho0 - 1| of a fluid particle, and its slot when the backend keeps it.
    pub max_density_deviation: f64,
    pub deviation_slot: Option<usize>,
    /// Lowest slot of a fluid particle outside the guard box (`Case::guard_box`).
    pub outside: Option<usize>,
    /// Lowest slot of a particle with a non-finite value, and which value.
    pub non_finite: Option<(usize, NonFinite)>,
    /// Slots a step needed beyond the capacity (the GPU's fixed buffers; 0 on the CPU).
    pub slots_needed: u64,
    pub slots: u64,
}

/// The next time step, the limit that sets it and the largest speed (for particle shifting), or why
/// the run must stop. `lookup` finds the particle a stop names (only when one does); the checks run in a fixed order: capacity,
/// a particle outside the box, a non-finite value, the density's departure from rho0.
pub fn check(
    case: &Case,
    r: &Reduction,
    lookup: &mut dyn FnMut(Locate) -> Particle,
) -> Result<(f64, DtLimit, f64), BlowUp> {
    let d = case.dimension;
    if r.slots_needed > 0 {
        return Err(BlowUp {
            quantity: "count",
            particle_id: 0,
            detail: format!(
                "beyond the capacity: the step needed {} particle slots but the GPU buffers hold {} (sized for the run to its end time with nothing leaving through the top); run to an earlier --until, or use --backend cpu",
                r.slots_needed, r.slots
            ),
        });
    }
    if let Some(slot) = r.outside {
        let p = lookup(Locate::Slot(slot));
        let (lo, hi) = case.guard_box();
        let x = &p.position;
        let out = (0..d).find(|&k| x[k] < lo[k] || x[k] > hi[k]).unwrap_or(d - 1);
        return Err(BlowUp {
            quantity: "position",
            particle_id: p.id,
            detail: format!(
                "{x:?} outside the domain and its base (the guard box is {lo:?} to {hi:?}): {}",
                escape_cause(out, d, x[out] < lo[out])
            ),
        });
    }
    if let Some((slot, which)) = r.non_finite {
        let quantity = match which {
            NonFinite::Position => "position",
            NonFinite::Density => "density",
            NonFinite::Velocity => "velocity",
            NonFinite::Acceleration => "acceleration",
            NonFinite::Unknown => "a value",
        };
        return Err(BlowUp {
            quantity,
            particle_id: lookup(Locate::Slot(slot)).id,
            detail: "that is not finite".into(),
        });
    }
    if r.max_density_deviation > MAX_DENSITY_DEVIATION {
        let p = lookup(r.deviation_slot.map_or(Locate::LargestDensityDeviation, Locate::Slot));
        return Err(BlowUp {
            quantity: "density",
            particle_id: p.id,
            detail: format!(
                "{:.4e} at [{}], {:.0} % from rho0 = {} (the guard allows {:.0} %): {}",
                p.density,
                p.position.iter().map(|x| format!("{:.4}", Num(*x))).collect::<Vec<_>>().join(", "),
                Num(100.0 * r.max_density_deviation),
                Num(case.rho0),
                100.0 * MAX_DENSITY_DEVIATION,
                // Far below rho0 the continuity sum also falls when a particle loses its neighbours
                // (a void opening around it), so the message names both causes.
                if p.density < case.rho0 {
                    format!(
                        "the particle has lost most of its neighbours (a void), or the flow is too fast for c0 = {}; raise the sound speed, or add density diffusion or particle shifting",
                        Num(case.c0)
                    )
                } else {
                    format!("the flow is too fast or too deep for c0 = {}; raise the sound speed", Num(case.c0))
                }
            ),
        });
    }
    let max_speed = r.max_speed_sq.sqrt();
    let (dt, limit) = match case.fixed_dt {
        Some(dt) => (dt, DtLimit::Fixed),
        None => case.stable_dt(max_speed, r.max_accel_sq.sqrt(), r.max_density),
    };
    Ok((dt, limit, max_speed))
}

/// The guard of a run over several ranks, from this rank's reduction: every rank gets the same next
/// time step or the same stop. The maxima are reduced over the ranks, which does not depend on their
/// order, so the time step is the one rank's bits. A stop names the particle one rank's guard would:
/// of the ranks that fail, those whose particle is outside or not finite first (the lowest rank, which
/// holds the lowest slot of one rank's array), then the largest density deviation.
pub fn check_over_ranks(
    case: &Case,
    local: &Reduction,
    lookup: &mut dyn FnMut(Locate) -> Particle,
    ranks: &crate::ranks::Ranks,
) -> Result<(f64, DtLimit, f64), BlowUp> {
    let failure = if local.slots_needed > 0 {
        1.0
    } else if local.outside.is_some() {
        2.0
    } else if local.non_finite.is_some() {
        3.0
    } else if local.max_density_deviation > MAX_DENSITY_DEVIATION {
        4.0
    } else {
        0.0
    };
    let all = ranks.gather(&[failure, local.max_density_deviation]);
    let worst = (1..=4).find_map(|kind| {
        let failing = (0..all.len()).filter(|&r| all[r][0] == kind as f64);
        if kind == 4 { failing.max_by(|&a, &b| all[a][1].total_cmp(&all[b][1]).then(b.cmp(&a))) } else { failing.min() }
    });
    if let Some(worst) = worst {
        let mine = (worst == ranks.rank()).then(|| match check(case, local, lookup) {
            Err(b) => b,
            Ok(_) => BlowUp { quantity: "a value", particle_id: 0, detail: "that failed the guard".into() },
        });
        return Err(shared_blow_up(ranks, worst, mine));
    }
    let mut maxima = [local.max_speed_sq, local.max_accel_sq, local.max_density, local.max_density_deviation];
    ranks.max(&mut maxima);
    let whole = Reduction {
        max_speed_sq: maxima[0],
        max_accel_sq: maxima[1],
        max_density: maxima[2],
        max_density_deviation: maxima[3],
        slots: local.slots,
        ..Reduction::default()
    };
    check(case, &whole, &mut |_| Particle::default())
}

/// The stop found by rank `from`, on every rank (its text sent as one value per byte).
fn shared_blow_up(ranks: &crate::ranks::Ranks, from: usize, mine: Option<BlowUp>) -> BlowUp {
    const QUANTITIES: [&str; 6] = ["count", "position", "density", "velocity", "acceleration", "a value"];
    let message = mine.map(|b| {
        let q = QUANTITIES.iter().position(|&q| q == b.quantity).unwrap_or(5);
        let mut m = vec![q as f64, f64::from_bits(b.particle_id)];
        m.extend(b.detail.bytes().map(f64::from));
        m
    });
    let to: Vec<Vec<f64>> = (0..ranks.size()).map(|_| message.clone().unwrap_or_default()).collect();
    let got = &ranks.exchange(&to)[from];
    let text: Vec<u8> = got.iter().skip(2).map(|&b| b as u8).collect();
    BlowUp {
        quantity: QUANTITIES[got.first().map_or(5, |&q| q as usize).min(5)],
        particle_id: got.get(1).map_or(0, |b| b.to_bits()),
        detail: format!("{} (on rank {from})", String::from_utf8_lossy(&text)),
    }
}

/// Why a particle left the guard box along `axis` (low side if `below`), and the fix.
pub fn escape_cause(axis: usize, dimension: usize, below: bool) -> String {
    if axis == dimension - 1 && below {
        "it went through the base; lower the time step (cfl) or raise the sound speed".to_string()
    } else if axis == dimension - 1 {
        "it left through the top, which is not open: set domain.open_top = true or make the domain taller".to_string()
    } else {
        format!(
            "it left through a side (axis {axis}) that is not periodic: this solver has no side walls, so fluid that reaches one leaves; set domain.periodic[{axis}] = true or widen the domain"
        )
    }
}
