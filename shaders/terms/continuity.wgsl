// Term `continuity` (CPU twin and source: src/cpu/terms/continuity.rs): m_j u_ij . grad_i W_ij, over
// the vertically symmetric band of a fixed particle's support; kernel gradient corrected with CORRECTION
// (shaders/terms/pressure.wgsl).
fn continuity(me: Pivot, q: Pair) -> f32 {
    if (!me.fluid && -q.r[params.axes.x] > me.band) {
        return 0.0;
    }
    if (CORRECT_CONTINUITY) {
        return q.m_j * q.f * dot(q.v, q.g);
    }
    return q.m_j * q.f * q.v_dot_r;
}
