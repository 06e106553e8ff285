// Term `density_diffusion` (CPU twin and source: src/cpu/terms/density_diffusion.rs): delta-SPH between
// fluid particles of rho~ = rho - rho_H from the eos stage, without its factor delta h c0
// (params.diffusion.x, applied once to the sum).
override DENSITY_DIFFUSION: bool = false;

fn density_diffusion(me: Pivot, q: Pair) -> f32 {
    if (kind[q.j] != FLUID) {
        return 0.0;
    }
    let h = params.kernel.h.x;
    return -(2.0 * (diffusion_density[q.j] - me.rho_dd) * q.f * q.r2 / (q.r2 + REGULARISATION * h * h) * q.m_j / q.rho_j);
}
