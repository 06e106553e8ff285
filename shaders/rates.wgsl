// Stage `rates` (CPU twin: src/cpu/rates.rs, where the equations and their sources are): one thread
// per particle sums over the neighbours in the 5^D cells around it the density rate (continuity) and
// the acceleration (pressure, artificial viscosity, viscosity, body force). The terms are override
// constants fixed when the pipeline is built from the scene's effects, so the loop holds only those.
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
// Density diffusion (delta-SPH with the hydrostatic correction; CPU twin and sources in
// src/cpu/rates.rs) between fluid particles, of rho - rho_H from the eos stage.
override DENSITY_DIFFUSION: bool = false;

struct RatesParams {
    kernel: KernelParams,
    // x: c0, y: alpha, z: beta, w: nu
    physics: vec4<f32>,
    body_force: vec4<f32>,
    // x: delta h c0 of density diffusion
    diffusion: vec4<f32>,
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
@group(0) @binding(9) var<storage, read> diffusion_density: array<f32>;

// The neighbour cell at offset o along an axis: its index and the periodic image shift, or -1.
fn neighbour_axis(c: u32, o: i32, axis: u32) -> vec2<f32> {
    let n = i32(grid.cells[axis]);
    var ck = i32(c) + o;
    var shift = 0.0;
    if (ck < 0 || ck >= n) {
        if ((grid.counts.z & (1u << axis)) == 0u) {
            return vec2<f32>(-1.0, 0.0);
        }
        if (ck < 0) {
            shift = -grid.length[axis];
            ck = ck + n;
        } else {
            shift = grid.length[axis];
            ck = ck - n;
        }
    }
    return vec2<f32>(f32(ck), shift);
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= grid.counts.x) {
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
    var grad_c = vec3<f32>(0.0);
    var grad_rho = vec3<f32>(0.0);
    var grad_u = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var oz = -REACH; oz <= REACH; oz = oz + 1) {
        let nz = neighbour_axis(c.z, oz, 2u);
        if (nz.x < 0.0) { continue; }
        for (var oy = -REACH; oy <= REACH; oy = oy + 1) {
            let ny = neighbour_axis(c.y, oy, 1u);
            if (ny.x < 0.0) { continue; }
            for (var ox = -REACH; ox <= REACH; ox = ox + 1) {
                let nx = neighbour_axis(c.x, ox, 0u);
                if (nx.x < 0.0) { continue; }
                let cell = cell_linear(grid, vec3<u32>(u32(nx.x), u32(ny.x), u32(nz.x)));
                let xs = xi - vec3<f32>(nx.y, ny.y, nz.y);
                for (var j = start[cell]; j < start[cell + 1u]; j = j + 1u) {
                    let r = xs - pos[j].xyz;
                    let r2 = dot(r, r);
                    if (r2 >= params.kernel.support.x || j == i) { continue; }
                    let f = kernel_gradient_factor(params.kernel, sqrt(r2));
                    let m_j = pos[j].w;
                    let v = vi - pred[j].xyz;
                    let v_dot_r = dot(v, r);
                    drho = drho + m_j * f * v_dot_r;
                    if (!fluid_i) { continue; }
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
                    if (VISCOSITY) {
                        let c_v = m_j * params.physics.w * f * r2 * (rho_i + rho_j) / (rho_i * rho_j * (r2 + eps_h2));
                        a = a + c_v * v;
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
    if (DENSITY_DIFFUSION) {
        drho = drho + params.diffusion.x * dd;
    }
    acc[i] = vec4<f32>(a, drho);
    if (SHIFTING) {
        shift_grad[5u * i] = vec4<f32>(grad_c, 0.0);
        shift_grad[5u * i + 1u] = vec4<f32>(grad_rho, 0.0);
        shift_grad[5u * i + 2u] = vec4<f32>(grad_u[0], 0.0);
        shift_grad[5u * i + 3u] = vec4<f32>(grad_u[1], 0.0);
        shift_grad[5u * i + 4u] = vec4<f32>(grad_u[2], 0.0);
    }
}
