//! Lattice sites along one axis: where the fill, the base and the source's columns put particles.
//! Here rather than in `init` so that the scene's checks and counts need nothing from `init`.

/// Lattice sites along one axis of [lo, hi]: the whole cells of dx it holds. In f64, so that the count
/// of a tiny spacing can be checked before it is used (its usize would saturate); the 1e-9 keeps a
/// length that is a whole number of spacings from losing a site to round-off.
pub fn sites_along(lo: f64, hi: f64, dx: f64) -> f64 {
    ((hi - lo) / dx + 1e-9).floor()
}

/// The coordinate of lattice site i along an axis starting at lo: the centre of cell i.
pub fn site(lo: f64, i: usize, dx: f64) -> f64 {
    lo + (i as f64 + 0.5) * dx
}
