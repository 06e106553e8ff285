#!/usr/bin/env python3
"""What `plumesph analyse` has no column for, measured on a 2-D run's snapshots (h5py and numpy).
Needs h5py and numpy (apt: python3-h5py).

  plume_structure.py map RUN FROM            time-mean w, b and u on a 20 x 10 grid of the box
  plume_structure.py radial RUN FROM Z1,Z2   time-mean w and tracer against |x - x_c| at heights Z
  plume_structure.py widths RUN FROM         instantaneous half-width about each snapshot's own centre

FROM: the first snapshot time averaged. The box, source axis and base come from the snapshot's scene.
Used for docs/validation.md, "Why the quick plume entrains too fast".
"""
import glob
import sys
import tomllib

import h5py
import numpy as np


def snapshots(run, t_from):
    for path in sorted(glob.glob(f"{run}/snap_*.h5")):
        with h5py.File(path) as h:
            if h.attrs["time"] < t_from:
                continue
            fluid = h["kind"][:] == 0
            yield {
                "scene": tomllib.loads(h.attrs["scene"]),
                "x": h["position"][:][fluid],
                "u": h["velocity"][:][fluid],
                "volume": (h["mass"][:] / h["density"][:])[fluid],
                "b": h["buoyancy"][:][fluid] if "buoyancy" in h else np.zeros(fluid.sum()),
                "c": h["tracer"][:][fluid] if "tracer" in h else np.zeros(fluid.sum()),
            }


def box(scene):
    lo, hi = scene["domain"]["min"], scene["domain"]["max"]
    return lo, hi, scene["source"]["centre"][0], scene["particles"]["spacing"]


def field_map(run, t_from, nx=20, nz=10):
    sums, n = None, 0
    for s in snapshots(run, t_from):
        lo, hi, _, _ = box(s["scene"])
        ix = np.clip(((s["x"][:, 0] - lo[0]) / (hi[0] - lo[0]) * nx).astype(int), 0, nx - 1)
        iz = np.clip(((s["x"][:, 1] - lo[1]) / (hi[1] - lo[1]) * nz).astype(int), 0, nz - 1)
        v = s["volume"]
        terms = [v, v * s["u"][:, 1], v * s["b"], v * s["u"][:, 0]]
        if sums is None:
            sums = np.zeros((len(terms), nz, nx))
        for q, t in enumerate(terms):
            np.add.at(sums[q], (iz, ix), t)
        n += 1
    print(f"{n} snapshots; rows from the top, values x 100")
    for name, q in [("w", 1), ("b", 2), ("u", 3)]:
        print(name)
        for j in range(nz - 1, -1, -1):
            z = lo[1] + (j + 0.5) * (hi[1] - lo[1]) / nz
            print(f"{z:5.2f} " + " ".join(f"{100 * sums[q, j, i] / max(sums[0, j, i], 1e-30):+4.0f}" for i in range(nx)))


def radial(run, t_from, heights, bins=40):
    acc, n = {z: np.zeros((3, bins)) for z in heights}, 0
    for s in snapshots(run, t_from):
        lo, _, xc, dx = box(s["scene"])
        z = s["x"][:, 1] - lo[1]
        k = (np.abs(s["x"][:, 0] - xc) / dx).astype(int)
        for zz in heights:
            sel = (np.abs(z - zz) < dx) & (k < bins)
            v = s["volume"][sel]
            for q, t in enumerate([v, v * s["u"][sel, 1], v * s["c"][sel]]):
                np.add.at(acc[zz][q], k[sel], t)
        n += 1
    print(f"{n} snapshots; r: mean w / mean tracer, bins one spacing wide")
    for zz in heights:
        a = acc[zz]
        w, c = a[1] / np.maximum(a[0], 1e-30), a[2] / np.maximum(a[0], 1e-30)
        print(f"z = {zz}: " + " ".join(f"{(i + 0.5) * dx:.3f}:{w[i]:+.3f}/{c[i]:.2f}" for i in range(bins)))


def widths(run, t_from, heights=(0.2, 0.3, 0.4, 0.5, 0.6, 0.7), bin_width=0.0125, reach=0.4):
    found = {z: [] for z in heights}
    for s in snapshots(run, t_from):
        lo, _, xc, dx = box(s["scene"])
        edges = np.arange(xc - reach, xc + reach + 1e-9, bin_width)
        centres = 0.5 * (edges[1:] + edges[:-1])
        for z in heights:
            sel = (np.abs(s["x"][:, 1] - lo[1] - z) < bin_width) & (np.abs(s["x"][:, 0] - xc) < reach)
            k = np.digitize(s["x"][sel, 0], edges) - 1
            w = s["u"][sel, 1]
            profile = np.array([w[k == i].mean() if np.any(k == i) else np.nan for i in range(len(centres))])
            peak = np.nanargmax(profile)
            left, right = peak, peak
            while left > 0 and profile[left - 1] > 0.5 * profile[peak]:
                left -= 1
            while right < len(profile) - 1 and profile[right + 1] > 0.5 * profile[peak]:
                right += 1
            found[z].append((centres[peak], profile[peak], (right - left + 1) * bin_width / 2))
    for z in heights:
        a = np.array(found[z])
        print(f"z = {z}: centre {a[:, 0].mean():.3f} (std {a[:, 0].std():.4f}), w_c {a[:, 1].mean():.3f}, "
              f"half-width {a[:, 2].mean():.4f} (bins {bin_width} wide)")


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__)
    what, run, t_from = sys.argv[1], sys.argv[2], float(sys.argv[3])
    if what == "map":
        field_map(run, t_from)
    elif what == "radial":
        radial(run, t_from, [float(z) for z in sys.argv[4].split(",")])
    elif what == "widths":
        widths(run, t_from)
    else:
        sys.exit(__doc__)
