// Stage `correction` (CPU twin and source: src/cpu/correction.rs): each fluid particle's kernel
// gradient correction L_i = M_i^-1, M_i = -sum_j V_j F_ij x_ij (x) x_ij, from its neighbours in the
// 5^D cells around it (the loop of shaders/rates.wgsl); the identity for the other kinds and where
// det M < SINGULAR. Three vec4 per particle: the rows of L (2-D: the third is (0, 0, 1)), the first's w
// the normalisation n of Morris's operator (1 where L is the identity).
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/kernel.wgsl
//#include common/particle.wgsl

const SINGULAR: f32 = 0.01;

struct CorrectionParams {
    kernel: KernelParams,
    // x: the dimension
    counts: vec4<u32>,
}

@group(0) @binding(0) var<uniform> grid: Grid;
@group(0) @binding(1) var<uniform> params: CorrectionParams;
@group(0) @binding(2) var<storage, read> start: array<u32>;
@group(0) @binding(3) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read> pred: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read> kind: array<u32>;
@group(0) @binding(6) var<storage, read_write> correction: array<vec4<f32>>;

// det M (2-D: of the upper 2 x 2 block, M's third row and column being zero).
fn moment_determinant(m: mat3x3<f32>) -> f32 {
    if (params.counts.x == 2u) {
        return m[0][0] * m[1][1] - m[0][1] * m[1][0];
    }
    return determinant(m);
}

// M^-1 for det M = det (2-D: the upper 2 x 2 block's, with 1 on the diagonal below it).
fn inverse(m: mat3x3<f32>, det: f32) -> mat3x3<f32> {
    if (params.counts.x == 2u) {
        let inv = 1.0 / det;
        return mat3x3<f32>(vec3<f32>(m[1][1] * inv, -m[0][1] * inv, 0.0),
                           vec3<f32>(-m[1][0] * inv, m[0][0] * inv, 0.0),
                           vec3<f32>(0.0, 0.0, 1.0));
    }
    // The adjugate over the determinant: the columns' cross products give the inverse's rows.
    let inv = 1.0 / det;
    return transpose(mat3x3<f32>(cross(m[1], m[2]) * inv, cross(m[2], m[0]) * inv, cross(m[0], m[1]) * inv));
}

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= grid.counts.x) {
        return;
    }
    var l = mat3x3<f32>(vec3<f32>(1.0, 0.0, 0.0), vec3<f32>(0.0, 1.0, 0.0), vec3<f32>(0.0, 0.0, 1.0));
    var norm = 1.0;
    if (kind[i] == FLUID) {
        let xi = pos[i].xyz;
        let c = cell_coords(grid, pos[i]);
        var m = mat3x3<f32>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
        var quartic = 0.0;
        let eps_h2 = REGULARISATION * params.kernel.h.x * params.kernel.h.x;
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
                        let w = -(pos[j].w / pred[j].w) * kernel_gradient_factor(params.kernel, sqrt(r2));
                        m = m + mat3x3<f32>(w * r.x * r, w * r.y * r, w * r.z * r);
                        quartic = quartic + w * r2 * r2 / (r2 + eps_h2);
                    }
                }
            }
        }
        let det = moment_determinant(m);
        if (det >= SINGULAR) {
            l = inverse(m, det);
            norm = f32(params.counts.x) / quartic;
        }
    }
    // m and l are symmetric (to round-off: this M is the transpose of the CPU twin's): columns are rows.
    correction[3u * i] = vec4<f32>(l[0], norm);
    correction[3u * i + 1u] = vec4<f32>(l[1], 0.0);
    correction[3u * i + 2u] = vec4<f32>(l[2], 0.0);
}
