// Term `scalar_diffusion` (CPU twin and source: src/cpu/terms/scalar_diffusion.rs): the scalars' rates
// kappa (phi_ij where the scalar follows the eddy viscosity) times Morris's operator times
// (phi_i - phi_j). SCALARS: 0, 1 or 2, their predictions in scal.zw and their rates written to dscal.xy;
// params.kappa.xy their diffusivities, bit s of params.axes.y set where scalar s follows the profile.
override SCALARS: u32 = 0u;

fn scalar_diffusion(me: Pivot, q: Pair, m: vec2<f32>) -> vec2<f32> {
    let dphi = me.phi - scal[q.j].zw;
    let kappa = select(params.kappa.xy, params.kappa.xy * m.y,
                       vec2<bool>((params.axes.y & 1u) != 0u, (params.axes.y & 2u) != 0u));
    var ds = vec2<f32>(kappa.x * m.x * dphi.x, 0.0);
    if (SCALARS > 1u) {
        ds.y = kappa.y * m.x * dphi.y;
    }
    return ds;
}
