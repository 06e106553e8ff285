// Term `shifting` (CPU twin and source: src/cpu/terms/shifting.rs): the gradients of particle shifting,
// grad C with the tensile correction (R = 0.2, n = 4), grad rho and the rows of grad u, five vec4 per
// particle in shift_grad. params.kernel.support.y: 1/W(dx).
override SHIFTING: bool = false;

struct ShiftSums {
    c: vec3<f32>,
    rho: vec3<f32>,
    // Column k holds row k of grad u: d u_k / d x_l.
    u: mat3x3<f32>,
}

fn shifting(g: ShiftSums, me: Pivot, q: Pair) -> ShiftSums {
    let vf = q.m_j / q.rho_j * q.f;
    let w = kernel_value(params.kernel, sqrt(q.r2)) * params.kernel.support.y;
    let w2 = w * w;
    var s = g;
    s.c = s.c + vf * (1.0 + 0.2 * w2 * w2) * q.r;
    s.rho = s.rho + vf * (q.rho_j - me.rho) * q.r;
    s.u[0] = s.u[0] - vf * q.v.x * q.r;
    s.u[1] = s.u[1] - vf * q.v.y * q.r;
    s.u[2] = s.u[2] - vf * q.v.z * q.r;
    return s;
}
