// A particle as it crosses to another rank (stages `migrate` and `halo`; host: src/gpu/domain.rs;
// the CPU twin's record: src/cpu/domain.rs, `record_len`): RECORD_WORDS u32 words, pos (mass in w),
// vel (density in w), pred (predicted velocity, density in w), scal (the scalars xy, their
// predictions zw; zero without scalars), then kind, id, where it goes and a spare word. The bindings
// 1-11 below are both stages'; the including shader declares binding 0 (its parameters) and any
// after 11. Include common/grid.wgsl first.
const RECORD_WORDS: u32 = 20u;

// Whether the particles carry scalars (buoyancy, tracer); without, `scal` is a placeholder.
override SCALARS: bool = false;

@group(0) @binding(1) var<uniform> grid: Grid;
@group(0) @binding(2) var<storage, read_write> pos: array<vec4<f32>>;
@group(0) @binding(3) var<storage, read_write> vel: array<vec4<f32>>;
@group(0) @binding(4) var<storage, read_write> pred: array<vec4<f32>>;
@group(0) @binding(5) var<storage, read_write> kind: array<u32>;
@group(0) @binding(6) var<storage, read_write> id: array<u32>;
@group(0) @binding(7) var<storage, read_write> scal: array<vec4<f32>>;
// Per slot: 1 if its particle leaves, and where to; the exclusive scan of the flags (slots + 1).
@group(0) @binding(8) var<storage, read_write> flags: array<u32>;
@group(0) @binding(9) var<storage, read_write> dest: array<u32>;
@group(0) @binding(10) var<storage, read> rank: array<u32>;
@group(0) @binding(11) var<storage, read_write> records: array<u32>;

fn put4(at: u32, v: vec4<f32>) {
    let w = bitcast<vec4<u32>>(v);
    records[at] = w.x;
    records[at + 1u] = w.y;
    records[at + 2u] = w.z;
    records[at + 3u] = w.w;
}

fn get4(at: u32) -> vec4<f32> {
    return bitcast<vec4<f32>>(vec4<u32>(records[at], records[at + 1u], records[at + 2u], records[at + 3u]));
}

// Record r from the particle in slot i, bound for `to`.
fn write_record(r: u32, i: u32, to: u32) {
    let at = r * RECORD_WORDS;
    put4(at, pos[i]);
    put4(at + 4u, vel[i]);
    put4(at + 8u, pred[i]);
    var s = vec4<f32>(0.0);
    if (SCALARS) {
        s = scal[i];
    }
    put4(at + 12u, s);
    records[at + 16u] = kind[i];
    records[at + 17u] = id[i];
    records[at + 18u] = to;
    records[at + 19u] = 0u;
}

// The particle of record r into slot `slot`.
fn read_record(r: u32, slot: u32) {
    let at = r * RECORD_WORDS;
    pos[slot] = get4(at);
    vel[slot] = get4(at + 4u);
    pred[slot] = get4(at + 8u);
    if (SCALARS) {
        scal[slot] = get4(at + 12u);
    }
    kind[slot] = records[at + 16u];
    id[slot] = records[at + 17u];
}
