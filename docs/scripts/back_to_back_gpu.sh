#!/usr/bin/env bash
# Back-to-back timing of two plumesph binaries on this machine's GPU adapter (docs/performance.md,
# "The step without host round trips"): the bench rows and a whole GPU run, the binaries alternated
# twice so that the machine's drift falls on both. Run from the repository root:
#   docs/scripts/back_to_back_gpu.sh OLD_BINARY NEW_BINARY
set -eu
old=$1; new=$2
for round in 1 2; do
  for bin in "$old" "$new"; do
    echo "== $bin, round $round"
    "$bin" bench --sizes 10k,100k --dims 2,3 --backend both --precision f32 --min-seconds 2 | grep '^| [23]-D'
  done
done
for bin in "$old" "$new" "$old" "$new"; do
  out=$(mktemp -d)
  start=$(date +%s.%N)
  "$bin" run cases/taylor_green_2d.toml --backend gpu --until 0.5 --out "$out" > "$out.log" 2>&1
  end=$(date +%s.%N)
  echo "$bin: Taylor-Green to t = 0.5 on the GPU in $(echo "$end - $start" | bc) s"
  rm -rf "$out" "$out.log"
done
