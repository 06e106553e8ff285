// Morris's diffusion operator, shared by the viscosity and scalar diffusion terms (CPU twin and source:
// src/cpu/terms/morris.rs): x, m_j (rho_i + rho_j) / (rho_i rho_j) F r^2 / (r^2 + 0.01 h^2); y, the eddy
// profile's pair factor (phi_i + phi_j) / 2 (1 without a profile).
// A height-dependent eddy viscosity nu0 phi(z) (`effects.viscosity.profile`), phi(z) =
// min((1 + (z - column.y)^+ column.z)^p, eddy.x), p = column.w: 1/2 (planar jet), 1 (line plume, the
// round jet's potential core), 2/3 (round plume).
override EDDY: bool = false;
// `[effects.gradient_correction] laplacian`: the operator times (n_i + n_j)/2 (shaders/correction.wgsl).
override NORMALISED: bool = false;

fn eddy_factor(z: f32) -> f32 {
    let x = 1.0 + max(z - params.column.y, 0.0) * params.column.z;
    let p = params.column.w;
    var phi: f32;
    if (p == 1.0) {
        phi = x;
    } else if (p == 0.5) {
        phi = sqrt(x);
    } else {
        phi = pow(x, p);
    }
    return min(phi, params.eddy.x);
}

fn morris(me: Pivot, q: Pair) -> vec2<f32> {
    let h = params.kernel.h.x;
    var coefficient = q.m_j * q.f * q.r2 * (me.rho + q.rho_j) / (me.rho * q.rho_j * (q.r2 + REGULARISATION * h * h));
    if (NORMALISED) {
        coefficient = coefficient * 0.5 * (me.norm + correction[3u * q.j].w);
    }
    var eddy = 1.0;
    if (EDDY) {
        eddy = 0.5 * (me.eddy + eddy_factor(pos[q.j][params.axes.x]));
    }
    return vec2<f32>(coefficient, eddy);
}
