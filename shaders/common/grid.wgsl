// The uniform cell grid, as src/cpu/grid.rs: cell coordinate floor((x - lo) / cell), clamped into the
// grid (periodic seam rounding, particles beyond a non-periodic side); axis 0 fastest.
struct Grid {
    lo: vec4<f32>,
    length: vec4<f32>,
    inv_cell: vec4<f32>,
    cells: vec4<u32>,
    // x: particle count, y: cell count, z: bit k set when axis k is periodic
    counts: vec4<u32>,
}

// REACH, how many cells away a neighbour can be (cells are at least h wide, the support is 2h), comes
// from src/step/layout.rs.
//#include common/layout.wgsl

fn cell_coords(grid: Grid, x: vec4<f32>) -> vec3<u32> {
    let c = floor((x.xyz - grid.lo.xyz) * grid.inv_cell.xyz);
    let hi = vec3<f32>(grid.cells.xyz) - vec3<f32>(1.0);
    return vec3<u32>(clamp(c, vec3<f32>(0.0), hi));
}

fn cell_linear(grid: Grid, c: vec3<u32>) -> u32 {
    return c.x + grid.cells.x * (c.y + grid.cells.y * c.z);
}

// The neighbour cell at offset o along an axis: its index and the periodic image shift, or -1.
fn neighbour_axis(grid: Grid, c: u32, o: i32, axis: u32) -> vec2<f32> {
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

// A run of neighbour cells along axis 0 that lie next to each other in memory, so one loop covers
// them (a cell holds only (h/dx)^D particles: a loop per cell would be mostly loop overhead). As in
// src/cpu/grid.rs, a row's cells within REACH of cx are part 0, the part inside the grid; on a
// periodic axis 0 the cells past the low edge (part 1) and past the high edge (part 2) wrap as one
// run each, with the image shift to subtract from the position. The CPU twin visits the same runs
// in the same order, so both sum a particle's neighbours in one order.
struct CellRun {
    first: u32,
    last: u32,
    shift: f32,
    valid: bool,
}

// `row`: the linear index of the row's cell at x = 0.
fn row_run(grid: Grid, cx: u32, row: u32, part: u32) -> CellRun {
    let n = i32(grid.cells.x);
    let a = i32(cx) - REACH;
    let b = i32(cx) + REACH;
    if (part == 0u) {
        return CellRun(row + u32(max(a, 0)), row + u32(min(b, n - 1)), 0.0, true);
    }
    let wraps = (grid.counts.z & 1u) != 0u && n >= 2 * REACH + 1;
    if (wraps && part == 1u && a < 0) {
        return CellRun(row + u32(n + a), row + u32(n - 1), -grid.length.x, true);
    }
    if (wraps && part == 2u && b >= n) {
        return CellRun(row, row + u32(b - n), grid.length.x, true);
    }
    return CellRun(0u, 0u, 0.0, false);
}
