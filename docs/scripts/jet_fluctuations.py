#!/usr/bin/env python3
"""Mean and rms vertical velocity of a 2-D jet run against the distance from its axis, in three height
bands, over the snapshots with t >= T0 (default 4): how steady the jet is (docs/validation.md, session 13).

    python3 docs/scripts/jet_fluctuations.py RUN_DIR AXIS_X [T0]

Needs only h5dump (the HDF5 tools that .ci/run installs), not h5py. Fluid particles only (kind 0),
in bins one particle spacing wide: the quick jet's 0.0125, or the environment's DX.
"""
import glob, math, os, sys

from h5read import dataset, time_of


def main():
    run, axis = sys.argv[1], float(sys.argv[2])
    t0 = float(sys.argv[3]) if len(sys.argv) > 3 else 4.0
    dx = float(os.environ.get("DX", "0.0125"))
    bands, bins = [(0.3, 0.35), (0.5, 0.55), (0.8, 0.85)], 30
    sums = {b: [[0, 0.0, 0.0] for _ in range(bins)] for b in bands}
    for path in sorted(glob.glob(os.path.join(run, "snap_*.h5"))):
        if time_of(path) < t0:
            continue
        pos, vel, kind = dataset(path, "position"), dataset(path, "velocity"), dataset(path, "kind")
        for i, k in enumerate(kind):
            if k != 0:
                continue
            z, j = pos[2 * i + 1], int(abs(pos[2 * i] - axis) / dx)
            for b in bands:
                if b[0] <= z < b[1] and j < bins:
                    w = vel[2 * i + 1]
                    s = sums[b][j]
                    s[0] += 1
                    s[1] += w
                    s[2] += w * w
    for b in bands:
        n, sw, _ = sums[b][0]
        if n == 0:
            print(f"band z = {b}: no fluid on the axis")
            continue
        wc = sw / n
        print(f"band z = {b}: w_c = {wc:.4f}")
        for j, (n, sw, sww) in enumerate(sums[b]):
            if n:
                mean = sw / n
                rms = math.sqrt(max(sww / n - mean * mean, 0.0))
                print(f"  x = {(j + 0.5) * dx:.4f}  w/w_c = {mean / wc:7.3f}  w_rms/w_c = {rms / wc:6.3f}")


if __name__ == "__main__":
    main()
