//! CPU throughput: time per leapfrog step (the full step: kick, drift, counting sort, rates pass, kick,
//! time-step control) for periodic boxes of about 10 k and 100 k particles in 2-D and 100 k in 3-D,
//! reported by criterion; the particle-steps per second follow as particles / time per step.
//! The scenes are those of `plumesph bench` (src/commands/bench.rs), which also times the GPU path.
//! Run: cargo bench --bench throughput

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use plumesph::commands::bench::scene;
use plumesph::cpu::Solver;
use plumesph::init::initial_particles;

fn bench_case<const D: usize>(c: &mut Criterion, name: &str, n: usize) {
    let case = scene(D, n).expect("the bench scene");
    let mut s64 = Solver::<f64, D>::new(&case, initial_particles::<f64, D>(&case)).unwrap();
    let mut s32 = Solver::<f32, D>::new(&case, initial_particles::<f32, D>(&case)).unwrap();
    let mut group = c.benchmark_group(name);
    group.sample_size(10);
    group.throughput(Throughput::Elements(s64.len() as u64));
    group.bench_function("f64", |b| b.iter(|| s64.advance(s64.dt).unwrap()));
    group.bench_function("f32", |b| b.iter(|| s32.advance(s32.dt).unwrap()));
    group.finish();
}

fn throughput(c: &mut Criterion) {
    bench_case::<2>(c, "step_2d_10k", 100);
    bench_case::<2>(c, "step_2d_100k", 316);
    bench_case::<3>(c, "step_3d_100k", 46);
}

// No plots: criterion draws them with system fonts, which a headless machine may not have (it
// panicked with FontUnavailable on a fresh one); the figures are in the terminal and target/criterion.
criterion_group! {
    name = benches;
    config = Criterion::default().without_plots();
    targets = throughput
}
criterion_main!(benches);
