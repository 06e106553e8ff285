// Stage `bin` (CPU twin: src/cpu/bin.rs): each particle's cell index, and the particle count of
// every cell by atomic increments. Free slots (kind FREE) go to a sentinel cell after the grid's
// (index: the cell count), so the sort gathers them at the end. `count` must be zeroed before the
// dispatch.
//#include common/dispatch.wgsl
//#include common/grid.wgsl
//#include common/particle.wgsl

@group(0) @binding(0) var<uniform> grid: Grid;
@group(0) @binding(1) var<storage, read> pos: array<vec4<f32>>;
@group(0) @binding(2) var<storage, read_write> cell: array<u32>;
@group(0) @binding(3) var<storage, read_write> count: array<atomic<u32>>;
@group(0) @binding(4) var<storage, read> kind: array<u32>;

@compute @workgroup_size(64)
fn main(@builtin(workgroup_id) wid: vec3<u32>, @builtin(num_workgroups) nwg: vec3<u32>,
        @builtin(local_invocation_index) lid: u32) {
    let i = item_index(wid, nwg, lid);
    if (i >= grid.counts.x) {
        return;
    }
    var c = grid.counts.y;
    if (kind[i] != FREE) {
        c = cell_linear(grid, cell_coords(grid, pos[i]));
    }
    cell[i] = c;
    atomicAdd(&count[c], 1u);
}
