// Stage `rates` (CPU twin: src/cpu/rates.rs): one thread per particle sums over the neighbours in the
// 5^D cells around it, a row of cells at a time (`row_run`), the density rate and the acceleration
// from the pair terms of shaders/terms/ (one file per term, named as its CPU twin in src/cpu/terms/,
// where the equations and their sources are), then the body force. A term's override constant,
// fixed when the pipeline is built from the scene's effects (`step::terms`), switches it, so the loop
// holds only the scene's terms.
// Free slots (kind FREE) get zero rates; inflow and outlet particles no density rate.
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/kernel.wgsl
//#include common/particle.wgsl
//#include terms/continuity.wgsl
//#include terms/pressure.wgsl
//#include terms/artificial_viscosity.wgsl
//#include terms/morris.wgsl
//#include terms/viscosity.wgsl
//#include terms/density_diffusion.wgsl
//#include terms/shifting.wgsl
//#include terms/scalar_diffusion.wgsl

struct RatesParams {
    kernel: KernelParams,
    // x: c0, y: alpha, z: beta, w: nu
    physics: vec4<f32>,
    body_force: vec4<f32>,
    // xy: the scalars' diffusivities kappa, in record order
    kappa: vec4<f32>,
    // x: height of the base's floor; the eddy profile phi(z) = (1 + (z - y)^+ z)^(1/2 if w = 1, else 1)
    column: vec4<f32>,
    // x: vertical axis, y: bit s set if scalar s's diffusivity follows the eddy profile
    axes: vec4<u32>,
    // x: delta h c0 of density diffusion
    diffusion: vec4<f32>,
    // x: the eddy profile's largest phi (the potential core's far field; f32's largest uncapped)
    eddy: vec4<f32>,
}

// Particle i's values that its pair terms use.
struct Pivot {
    rho: f32,
    p_term: f32,
    fluid: bool,
    // A fixed particle sums continuity over the vertically symmetric part of its support (CPU twin).
    band: f32,
    phi: vec2<f32>,
    eddy: f32,
    rho_dd: f32,
    // Morris's operator's normalisation n_i (NORMALISED).
    norm: f32,
}

// One pair (i, j), with x_ij = r, u_ij = v and grad_i W_ij = f r; with CORRECTION, f g in the pressure
// and continuity terms, g = (L_i + L_j)/2 r (r without).
struct Pair {
    j: u32,
    r: vec3<f32>,
    g: vec3<f32>,
    r2: f32,
    f: f32,
    m_j: f32,
    v: vec3<f32>,
    v_dot_r: f32,
    rho_j: f32,
}

@group(0) @binding(0) var<uniform> grid: Grid;
@group(0) @binding(1) var<uniform> params: RatesParams;
@group(0) @binding(2) var<storage, read> start: array<u32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> pred: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> p_term: array<f32>;
@group(0) @binding(6) var<storage, read> kind: array<u32>;
@group(0) @binding(7) var<storage, read_write> acc: array<vec4<f32>>;
@group(0) @binding(8) var<storage, read_write> shift_grad: array<vec4<f32>>;
@group(0) @binding(9) var<storage, read> scal: array<vec4<f32>>;
@group(0) @binding(10) var<storage, read_write> dscal: array<vec2<f32>>;
@group(0) @binding(11) var<storage, read> diffusion_density: array<f32>;
// Three vec4 per particle, the rows of its kernel gradient correction (stage `correction`).
@group(0) @binding(12) var<storage, read> correction: array<vec4<f32>>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= grid.counts.x) {
        return;
    }
    if (kind[i] == FREE) {
        acc[i] = vec4<f32>(0.0);
        if (SCALARS > 0u) {
            dscal[i] = vec2<f32>(0.0);
        }
        return;
    }
    let xi = pos[i].xyz;
    let vi = pred[i].xyz;
    let fluid_i = kind[i] == FLUID;
    var me = Pivot(pred[i].w, 0.0, fluid_i, xi[params.axes.x] - params.column.x, vec2<f32>(0.0), 1.0, 0.0, 1.0);
    if (PRESSURE) {
        me.p_term = p_term[i];
    }
    if (DENSITY_DIFFUSION) {
        me.rho_dd = diffusion_density[i];
    }
    if (SCALARS > 0u) {
        me.phi = scal[i].zw;
    }
    if (EDDY) {
        me.eddy = eddy_factor(xi[params.axes.x]);
    }
    var li = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    if (CORRECTION) {
        li = mat3x3<f32>(correction[3u * i].xyz, correction[3u * i + 1u].xyz, correction[3u * i + 2u].xyz);
    }
    if (NORMALISED) {
        me.norm = correction[3u * i].w;
    }
    let c = cell_coords(grid, pos[i]);
    var drho = 0.0;
    var dd = 0.0;
    var a = vec3<f32>(0.0);
    var ds = vec2<f32>(0.0);
    var grad = ShiftSums(vec3<f32>(0.0), vec3<f32>(0.0), mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0)));
    for (var oz = -REACH; oz <= REACH; oz = oz + 1) {
        let nz = neighbour_axis(grid, c.z, oz, 2u);
        if (nz.x < 0.0) { continue; }
        for (var oy = -REACH; oy <= REACH; oy = oy + 1) {
            let ny = neighbour_axis(grid, c.y, oy, 1u);
            if (ny.x < 0.0) { continue; }
            let row = cell_linear(grid, vec3<u32>(0u, u32(ny.x), u32(nz.x)));
            for (var part = 0u; part < 3u; part = part + 1u) {
                let run = row_run(grid, c.x, row, part);
                if (!run.valid) { continue; }
                let xs = xi - vec3<f32>(run.shift, ny.y, nz.y);
                for (var j = start[run.first]; j < start[run.last + 1u]; j = j + 1u) {
                    let r = xs - pos[j].xyz;
                    let r2 = dot(r, r);
                    if (r2 >= params.kernel.support.x || j == i) { continue; }
                    let v = vi - pred[j].xyz;
                    var g = r;
                    if (CORRECTION) {
                        g = corrected(li, j, r);
                    }
                    let q = Pair(j, r, g, r2, kernel_gradient_factor(params.kernel, sqrt(r2)), pos[j].w, v, dot(v, r),
                                 pred[j].w);
                    drho = drho + continuity(me, q);
                    if (!fluid_i) { continue; }
                    if (DENSITY_DIFFUSION) {
                        dd = dd + density_diffusion(me, q);
                    }
                    if (SHIFTING) {
                        grad = shifting(grad, me, q);
                    }
                    // The x_ij coefficient, then the u_ij coefficient (CPU twin: terms::Composed).
                    var c_r = 0.0;
                    if (PRESSURE) {
                        if (CORRECTION) {
                            a = a + pressure(me, q) * g;
                        } else {
                            c_r = c_r + pressure(me, q);
                        }
                    }
                    if (ARTIFICIAL_VISCOSITY) {
                        c_r = c_r + artificial_viscosity(me, q);
                    }
                    a = a + c_r * r;
                    if (VISCOSITY || SCALARS > 0u) {
                        let m = morris(me, q);
                        if (VISCOSITY) {
                            a = a + viscosity(m) * v;
                        }
                        if (SCALARS > 0u) {
                            ds = ds + scalar_diffusion(me, q, m);
                        }
                    }
                }
            }
        }
    }
    if (fluid_i) {
        a = a + params.body_force.xyz;
    } else {
        a = vec3<f32>(0.0);
    }
    // Inflow and outlet particles carry the ambient's density (the `inject` and `outlet` stages set
    // it): no density rate.
    if (kind[i] == INFLOW || kind[i] == OUTLET) {
        drho = 0.0;
    }
    if (DENSITY_DIFFUSION) {
        drho = drho + params.diffusion.x * dd;
    }
    acc[i] = vec4<f32>(a, drho);
    if (SCALARS > 0u) {
        dscal[i] = ds;
    }
    if (SHIFTING) {
        shift_grad[5u * i] = vec4<f32>(grad.c, 0.0);
        shift_grad[5u * i + 1u] = vec4<f32>(grad.rho, 0.0);
        shift_grad[5u * i + 2u] = vec4<f32>(grad.u[0], 0.0);
        shift_grad[5u * i + 3u] = vec4<f32>(grad.u[1], 0.0);
        shift_grad[5u * i + 4u] = vec4<f32>(grad.u[2], 0.0);
    }
}
