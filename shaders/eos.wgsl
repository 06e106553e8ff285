// Stage `eos` (CPU twin: src/cpu/eos.rs): the pressure term p/rho^2 of every particle from its
// predicted density, once per particle so that the rates pass does no power or division for it.
// Tait: p = B[(rho/rho0)^gamma - 1] + p_b; linear: p = c0^2 (rho - rho0) + p_b.
// With density diffusion it also writes rho - rho_H(z), the departure from the reference profile
// rho_H = rho0 (1 + k (surface - z))^e that the delta-SPH term diffuses (CPU twin: `diffusion_density`).
//#include common/dispatch.wgsl

override DENSITY_DIFFUSION: bool = false;

struct EosParams {
    // x: rho0, y: B (Tait) or c0^2 (linear), z: gamma, w: background pressure
    eos: vec4<f32>,
    // x: particle count, y: 0 Tait, 1 linear, 2 no pressure, z: integer gamma (0: use pow),
    // w: the vertical axis
    counts: vec4<u32>,
    // Density diffusion's reference profile: x: k, y: surface, z: exponent e, w: 1 if e = 1 or k = 0
    reference: vec4<f32>,
}

// (1 + d)^n - 1 by the binomial expansion (CPU twin: `binomial_excess` in src/cpu/eos.rs): no
// cancellation near rho0, where x^n - 1 keeps only a few digits in f32.
fn binomial_excess(d: f32, n: u32) -> f32 {
    var sum = 1.0;
    var c = 1.0;
    for (var k = n - 1u; k >= 1u; k = k - 1u) {
        c = c * f32(k + 1u) / f32(n - k);
        sum = sum * d + c;
    }
    return d * sum;
}

@group(0) @binding(0) var<uniform> params: EosParams;
@group(0) @binding(1) var<storage, read> pred: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> p_term: array<f32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> diffusion_density: array<f32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= params.counts.x) {
        return;
    }
    let rho = pred[i].w;
    var p = 0.0;
    if (params.counts.y == 0u) {
        var excess = 0.0;
        if (params.counts.z > 0u) {
            excess = binomial_excess((rho - params.eos.x) / params.eos.x, params.counts.z);
        } else {
            excess = pow(rho / params.eos.x, params.eos.z) - 1.0;
        }
        p = params.eos.y * excess + params.eos.w;
    } else if (params.counts.y == 1u) {
        p = params.eos.y * (rho - params.eos.x) + params.eos.w;
    }
    p_term[i] = p / (rho * rho);
    if (DENSITY_DIFFUSION) {
        // (rho - rho0) - rho0 ((1 + x)^e - 1): the difference is taken before rounding to rho's size.
        let x = params.reference.x * (params.reference.y - pos[i][params.counts.w]);
        var profile = x;
        if (params.reference.w == 0.0) {
            profile = pow(max(1.0 + x, 0.0), params.reference.z) - 1.0;
        }
        diffusion_density[i] = (rho - params.eos.x) - params.eos.x * profile;
    }
}
