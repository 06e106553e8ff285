// The uniform cell grid, as src/cpu/grid.rs: cell coordinate floor((x - lo) / cell), clamped into the
// grid (periodic seam rounding, particles beyond a non-periodic side); axis 0 fastest.
struct Grid {
    lo: vec4<f32>,
    length: vec4<f32>,
    inv_cell: vec4<f32>,
    cells: vec4<u32>,
    // x: particle count, y: cell count, z: bit k set when axis k is periodic, w: the last axis (the
    // slabs' axis over ranks)
    counts: vec4<u32>,
    // On one rank of several (w = 1), its window of layers along the last axis (src/cpu/grid.rs's
    // `Window`): x the first layer (unwrapped: -1, -2 below layer 0 on a periodic axis), y the whole
    // grid's layers, z the window's layers below the rank's own. `cells` holds the window's layers.
    // The cells are stored with the rank's own layers first, then those above, then those below, so
    // that after the sort its own particles are the first slots and `trim` drops the rest in place.
    window: vec4<i32>,
}

// REACH, how many cells away a neighbour can be (cells are at least h wide, the support is 2h), comes
// from src/step/layout.rs.
//#include common/layout.wgsl

fn cell_coords(grid: Grid, x: vec4<f32>) -> vec3<u32> {
    let c = floor((x.xyz - grid.lo.xyz) * grid.inv_cell.xyz);
    let hi = vec3<f32>(grid.cells.xyz) - vec3<f32>(1.0);
    var cc = vec3<u32>(clamp(c, vec3<f32>(0.0), hi));
    if (grid.window.w != 0) {
        // The layer on the whole grid (the same arithmetic as one rank's), placed in the window.
        cc[grid.counts.w] = window_layer(grid, i32(global_layer(grid, x)));
    }
    return cc;
}

// A position's layer along the last axis on the whole grid (clamped as `cell_coords` clamps).
fn global_layer(grid: Grid, x: vec4<f32>) -> u32 {
    let a = grid.counts.w;
    let c = floor((x[a] - grid.lo[a]) * grid.inv_cell[a]);
    let layers = select(grid.cells[a], u32(grid.window.y), grid.window.w != 0);
    return u32(clamp(c, 0.0, f32(layers) - 1.0));
}

// Where whole-grid layer `layer` lies in the window: itself, or on a periodic axis its image one axis
// length below or above; clamped to the window's ends otherwise (as the CPU twin).
fn window_layer(grid: Grid, layer: i32) -> u32 {
    let a = grid.counts.w;
    let local = i32(grid.cells[a]);
    let n = grid.window.y;
    var u = layer - grid.window.x;
    if ((u < 0 || u >= local) && (grid.counts.z & (1u << a)) != 0u) {
        u = layer - n - grid.window.x;
        if (u < 0 || u >= local) {
            u = layer + n - grid.window.x;
        }
    }
    if (u < 0 || u >= local) {
        u = select(local - 1, 0, layer < grid.window.x);
    }
    return u32(u);
}

fn cell_linear(grid: Grid, c: vec3<u32>) -> u32 {
    var s = c;
    if (grid.window.w != 0) {
        // Own layers first, then those above, then those below (the struct's notes).
        let a = grid.counts.w;
        let below = u32(grid.window.z);
        s[a] = select(c[a] - below, c[a] + grid.cells[a] - below, c[a] < below);
    }
    return s.x + grid.cells.x * (s.y + grid.cells.y * s.z);
}

fn floor_div(a: i32, b: i32) -> i32 {
    let q = a / b;
    return select(q, q - 1, (a % b != 0) && ((a < 0) != (b < 0)));
}

// The neighbour cell at offset o along an axis: its index and the periodic image shift, or -1.
fn neighbour_axis(grid: Grid, c: u32, o: i32, axis: u32) -> vec2<f32> {
    let n = i32(grid.cells[axis]);
    var ck = i32(c) + o;
    var shift = 0.0;
    if (grid.window.w != 0 && axis == grid.counts.w) {
        // A rank's window: no wrap inside it; the image shift is the difference of the two layers'
        // images on the whole axis (none on a closed axis, where the window stops at the ends).
        if (ck < 0 || ck >= n) {
            return vec2<f32>(-1.0, 0.0);
        }
        let images = floor_div(ck + grid.window.x, grid.window.y) - floor_div(i32(c) + grid.window.x, grid.window.y);
        if (images < 0) {
            shift = -grid.length[axis];
        } else if (images > 0) {
            shift = grid.length[axis];
        }
        return vec2<f32>(f32(ck), shift);
    }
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
