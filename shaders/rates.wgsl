// Stage `rates` (CPU twin: src/cpu/rates.rs, where the equations and their sources are): one thread
// per particle sums over the neighbours in the 5^D cells around it, a row of cells at a time
// (`row_run`), the density rate (continuity) and the acceleration (pressure, artificial viscosity,
// viscosity, body force). The terms are override constants fixed when the pipeline is built from the
// scene's effects, so the loop holds only those.
// Free slots (kind FREE) get zero rates; inflow and outlet particles no density rate.
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/kernel.wgsl
//#include common/particle.wgsl

override PRESSURE: bool = true;
override ARTIFICIAL_VISCOSITY: bool = false;
override VISCOSITY: bool = false;
// Gradients for particle shifting (Lind et al. 2012; CPU twin in src/cpu/rates.rs): grad C with the
// tensile correction, grad rho, and the rows of grad u, five vec4 per particle.
override SHIFTING: bool = false;
// Transported scalars diffused in the pass (Cleary & Monaghan 1999; CPU twin in src/cpu/rates.rs):
// 0, 1 or 2, their predictions in scal.zw and their rates written to dscal.xy.
override SCALARS: u32 = 0u;
// A height-dependent eddy viscosity nu0 phi(z) (`effects.viscosity.profile`; CPU twin: EddyFactor in
// src/cpu/rates.rs): a pair uses (phi_i + phi_j)/2, and so do the diffusivities that follow nu.
override EDDY: bool = false;
// Density diffusion (delta-SPH with the hydrostatic correction; CPU twin and sources in
// src/cpu/rates.rs) between fluid particles, of rho - rho_H from the eos stage.
override DENSITY_DIFFUSION: bool = false;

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
}

fn eddy_factor(z: f32) -> f32 {
    let x = 1.0 + max(z - params.column.y, 0.0) * params.column.z;
    if (params.column.w != 0.0) {
        return sqrt(x);
    }
    return x;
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
    let rho_i = pred[i].w;
    let fluid_i = kind[i] == FLUID;
    var p_i = 0.0;
    if (PRESSURE) {
        p_i = p_term[i];
    }
    let h = params.kernel.h.x;
    let eps_h2 = 0.01 * h * h;
    let c = cell_coords(grid, pos[i]);
    var drho = 0.0;
    var dd = 0.0;
    var rho_dd_i = 0.0;
    if (DENSITY_DIFFUSION) {
        rho_dd_i = diffusion_density[i];
    }
    var a = vec3<f32>(0.0);
    var ds = vec2<f32>(0.0);
    var phi_i = vec2<f32>(0.0);
    if (SCALARS > 0u) {
        phi_i = scal[i].zw;
    }
    let vertical = params.axes.x;
    // A fixed particle sums continuity over the vertically symmetric part of its support (CPU twin).
    let band = xi[vertical] - params.column.x;
    var eddy_i = 1.0;
    if (EDDY) {
        eddy_i = eddy_factor(xi[vertical]);
    }
    var grad_c = vec3<f32>(0.0);
    var grad_rho = vec3<f32>(0.0);
    var grad_u = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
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
                    let f = kernel_gradient_factor(params.kernel, sqrt(r2));
                    let m_j = pos[j].w;
                    let v = vi - pred[j].xyz;
                    let v_dot_r = dot(v, r);
                    if (!fluid_i) {
                        if (-r[vertical] <= band) {
                            drho = drho + m_j * f * v_dot_r;
                        }
                        continue;
                    }
                    drho = drho + m_j * f * v_dot_r;
                    let rho_j = pred[j].w;
                    if (DENSITY_DIFFUSION && kind[j] == FLUID) {
                        dd = dd - 2.0 * (diffusion_density[j] - rho_dd_i) * f * r2 / (r2 + eps_h2) * m_j / rho_j;
                    }
                    if (SHIFTING) {
                        let vf = m_j / rho_j * f;
                        let w = kernel_value(params.kernel, sqrt(r2)) * params.kernel.support.y;
                        let w2 = w * w;
                        grad_c = grad_c + vf * (1.0 + 0.2 * w2 * w2) * r;
                        grad_rho = grad_rho + vf * (rho_j - rho_i) * r;
                        // Column k of the matrix holds row k of grad u: d u_k / d x_l.
                        grad_u[0] = grad_u[0] - vf * v.x * r;
                        grad_u[1] = grad_u[1] - vf * v.y * r;
                        grad_u[2] = grad_u[2] - vf * v.z * r;
                    }
                    var c_r = 0.0;
                    if (PRESSURE) {
                        c_r = c_r - m_j * (p_i + p_term[j]) * f;
                    }
                    if (ARTIFICIAL_VISCOSITY && v_dot_r < 0.0) {
                        let mu = h * v_dot_r / (r2 + eps_h2);
                        let pi = (-params.physics.y * params.physics.x * mu + params.physics.z * mu * mu)
                            / (0.5 * (rho_i + rho_j));
                        c_r = c_r - m_j * pi * f;
                    }
                    a = a + c_r * r;
                    // Morris's diffusion coefficient without the diffusivity, shared by viscosity and scalars.
                    var diffusion = 0.0;
                    if (VISCOSITY || SCALARS > 0u) {
                        diffusion = m_j * f * r2 * (rho_i + rho_j) / (rho_i * rho_j * (r2 + eps_h2));
                    }
                    var eddy = 1.0;
                    if (EDDY) {
                        eddy = 0.5 * (eddy_i + eddy_factor(pos[j][vertical]));
                    }
                    if (VISCOSITY) {
                        a = a + params.physics.w * eddy * diffusion * v;
                    }
                    if (SCALARS > 0u) {
                        let dphi = phi_i - scal[j].zw;
                        let kappa = select(params.kappa.xy, params.kappa.xy * eddy,
                                           vec2<bool>((params.axes.y & 1u) != 0u, (params.axes.y & 2u) != 0u));
                        ds.x = ds.x + kappa.x * diffusion * dphi.x;
                        if (SCALARS > 1u) {
                            ds.y = ds.y + kappa.y * diffusion * dphi.y;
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
        shift_grad[5u * i] = vec4<f32>(grad_c, 0.0);
        shift_grad[5u * i + 1u] = vec4<f32>(grad_rho, 0.0);
        shift_grad[5u * i + 2u] = vec4<f32>(grad_u[0], 0.0);
        shift_grad[5u * i + 3u] = vec4<f32>(grad_u[1], 0.0);
        shift_grad[5u * i + 4u] = vec4<f32>(grad_u[2], 0.0);
    }
}
