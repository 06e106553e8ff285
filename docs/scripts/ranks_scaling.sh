#!/usr/bin/env bash
# Strong scaling over MPI ranks on this machine (docs/performance.md, "Runs over MPI ranks"): the quick
# 3-D plume for STEPS steps on 1 rank x 2 threads against 2 ranks x 1 thread, alternated twice so that
# the machine's drift falls on both, and what the ranks sent per step. Run from the repository root
# after `cargo build --release --features mpi`:
#   docs/scripts/ranks_scaling.sh [STEPS]
set -eu
steps=${1:-300}
bin=${BIN:-target/release/plumesph}
mpi="mpirun --allow-run-as-root --oversubscribe"
for round in 1 2; do
  for how in "1x2" "2x1"; do
    out=$(mktemp -d)
    start=$(date +%s.%N)
    if [ "$how" = 1x2 ]; then
      "$bin" run cases/plume_3d_quick.toml --backend cpu --threads 2 --steps "$steps" --out "$out" > "$out.log" 2>&1
    else
      $mpi -np 2 "$bin" run cases/plume_3d_quick.toml --backend cpu --threads 1 --steps "$steps" --out "$out" > "$out.log" 2>&1
    fi
    end=$(date +%s.%N)
    echo "round $round, ranks x threads $how: $(echo "$end - $start" | bc) s wall for $steps steps (with start-up and snapshots)"
    grep -h "particles, \|sent per step" "$out.log" || true
    rm -rf "$out" "$out.log"
  done
done
