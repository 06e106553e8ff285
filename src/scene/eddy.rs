//! The eddy viscosity nu_T from the entrainment coefficient alpha and the source's scales
//! (docs/physics.md, "Eddy viscosity"). A constant-viscosity jet entrains at a rate set by nu alone:
//! the round (Schlichting) jet has Q = 8 nu z (top-hat fluxes without pi) and the planar (Bickley) jet
//! dQ/dz = 1.1006 (M nu)^(1/3) z^(-2/3). Equating these to the top-hat entrainment law of Morton,
//! Taylor & Turner (dQ/dz = 2 alpha b w round, 2 alpha w planar) gives the local relation
//!   nu_T = alpha (b w) / 4 (round, b the radius),  nu_T = 3 alpha (b w) / 8 (planar, b the full width),
//! with b w the product of the self-similar top-hat width and velocity at the matching height. For a
//! round jet b w = M^(1/2) is constant, so one nu_T holds at every height (the seed's nu_T = alpha/8pi
//! is this relation in its units, where the entrainment rate dQ/dz of the pi-convention flux is alpha).
//! Planar jets and plumes have b w growing with height, so a constant nu_T matches at one height only.

use super::Source;

/// nu_T for a source at height z_ref above it. Sources with buoyancy use the pure-plume solution (far
/// from the source buoyancy dominates); without buoyancy the pure jet's.
pub fn eddy_viscosity(dimension: usize, source: &Source, alpha: f64, z_ref: f64) -> f64 {
    let area = source.area(dimension);
    let w0 = source.velocity;
    let f0 = (area * w0 * source.buoyancy).abs();
    let m0 = area * w0 * w0;
    let bw = match (dimension, f0 > 0.0) {
        // Round jet: b w = M^(1/2).
        (3, false) => m0.sqrt(),
        // Round plume: b = 6 alpha z / 5 and Q = (6 alpha/5)(9 alpha/10)^(1/3) F^(1/3) z^(5/3).
        (3, true) => (0.9 * alpha * f0).cbrt() * z_ref.powf(2.0 / 3.0),
        // Planar jet: Q = b w = 2 (alpha M z)^(1/2).
        (_, false) => 2.0 * (alpha * m0 * z_ref).sqrt(),
        // Planar plume: Q = b w = (2 alpha)^(2/3) F^(1/3) z.
        (_, true) => (2.0 * alpha).powf(2.0 / 3.0) * f0.cbrt() * z_ref,
    };
    let c = if dimension == 3 { 0.25 } else { 0.375 };
    c * alpha * bw
}
