// Term `pressure` (CPU twin and source: src/cpu/terms/pressure.rs): its part of the x_ij coefficient,
// -m_j (p_i/rho_i^2 + p_j/rho_j^2) F.
override PRESSURE: bool = true;

fn pressure(me: Pivot, q: Pair) -> f32 {
    return -(q.m_j * (me.p_term + p_term[q.j]) * q.f);
}
