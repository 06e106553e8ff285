// A particle as it crosses to another rank (stages `migrate` and `halo`; host: src/gpu/domain.rs;
// the CPU twin's record: src/cpu/domain.rs, `record_len`): RECORD_WORDS u32 words, pos (mass in w),
// vel (density in w), pred (predicted velocity, density in w), scal (the scalars xy, their
// predictions zw; zero without scalars), then kind, id, where it goes and a spare word. The including
// shader declares pos, vel, pred, kind, id, scal, `records` (array<u32>) and the override SCALARS.
const RECORD_WORDS: u32 = 20u;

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
