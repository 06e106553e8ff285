// Term `pressure` (CPU twin and source: src/cpu/terms/pressure.rs): its part of the x_ij coefficient,
// -m_j (p_i/rho_i^2 + p_j/rho_j^2) F.
override PRESSURE: bool = true;
// `[effects.gradient_correction]`: the pair's gradient is F (L_i + L_j)/2 x_ij, its force no longer
// along x_ij (the pass adds it to the acceleration itself).
override CORRECTION: bool = false;
// The continuity term's gradient corrected as well (`continuity = true`, the default).
override CORRECT_CONTINUITY: bool = false;

fn pressure(me: Pivot, q: Pair) -> f32 {
    return -(q.m_j * (me.p_term + p_term[q.j]) * q.f);
}

// (L_i + L_j)/2 x_ij, with L_j from the `correction` stage's rows (L is symmetric).
fn corrected(li: mat3x3<f32>, j: u32, r: vec3<f32>) -> vec3<f32> {
    let lj = mat3x3<f32>(correction[3u * j].xyz, correction[3u * j + 1u].xyz, correction[3u * j + 2u].xyz);
    return 0.5 * ((li + lj) * r);
}
