// Term `artificial_viscosity` (CPU twin and source: src/cpu/terms/artificial_viscosity.rs): its part of
// the x_ij coefficient, -m_j Pi_ij F where u_ij . x_ij < 0. params.physics: x c0, y alpha, z beta.
override ARTIFICIAL_VISCOSITY: bool = false;

fn artificial_viscosity(me: Pivot, q: Pair) -> f32 {
    if (q.v_dot_r >= 0.0) {
        return 0.0;
    }
    let h = params.kernel.h.x;
    let mu = h * q.v_dot_r / (q.r2 + REGULARISATION * h * h);
    let pi = (-params.physics.y * params.physics.x * mu + params.physics.z * mu * mu) / (0.5 * (me.rho + q.rho_j));
    return -(q.m_j * pi * q.f);
}
