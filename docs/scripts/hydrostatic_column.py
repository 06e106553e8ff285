#!/usr/bin/env python3
"""The hydrostatic column's settling, per snapshot at the given times (docs/stability.md, "The hydrostatic
column"): the largest fluid speed, the mean relative pressure error below the top fifth
(|p - rho0 g d|/(rho0 g d), d the depth below the fill's top, as tests/suite/hydrostatic.rs), the mean
|rho - rho_H| of the fluid and the mean rho - rho_H of the lowest fluid layer (z < dx), rho_H the Tait
hydrostatic density rho0 (1 + gamma g d/c0^2)^(1/gamma).

    python3 docs/scripts/hydrostatic_column.py RUN_DIR [T1,T2,...]    (default 1,2,4)

For runs of cases/hydrostatic_2d.toml and its variants (rho0 = 1000, c0 = 31.3, gamma = 7, g = 9.81,
fill top 1.0, dx = 0.02: the constants below). Needs only h5dump, not h5py.
"""
import glob, sys

from h5read import dataset, time_of

RHO0, C0, GAMMA, G, SURFACE, DX = 1000.0, 31.3, 7.0, 9.81, 1.0, 0.02


def main():
    run = sys.argv[1]
    times = [float(t) for t in (sys.argv[2] if len(sys.argv) > 2 else "1,2,4").split(",")]
    k = GAMMA * G / C0**2
    for snap in sorted(glob.glob(f"{run}/snap_*.h5")):
        t = time_of(snap)
        if not any(abs(t - w) < 1e-9 for w in times):
            continue
        kind, pos, vel = dataset(snap, "/kind"), dataset(snap, "/position"), dataset(snap, "/velocity")
        p, rho = dataset(snap, "/pressure"), dataset(snap, "/density")
        speed, perr, n, dev, low = 0.0, 0.0, 0, [], []
        for i, kd in enumerate(kind):
            if kd != 0:
                continue
            z = pos[2 * i + 1]
            d = SURFACE - z
            speed = max(speed, (vel[2 * i] ** 2 + vel[2 * i + 1] ** 2) ** 0.5)
            if d > 0.2 * SURFACE:
                perr += abs(p[i] - RHO0 * G * d) / (RHO0 * G * d)
                n += 1
            excess = rho[i] - RHO0 * (1 + k * max(d, 0.0)) ** (1 / GAMMA)
            dev.append(abs(excess))
            if z < DX:
                low.append(excess)
        print(f"t = {t:g}: speed {speed:.2e} m/s, pressure error {100 * perr / n:.1f} %, "
              f"mean |rho - rho_H| {sum(dev) / len(dev):.3f}, lowest layer rho - rho_H "
              f"{sum(low) / max(len(low), 1):.3f} kg/m^3")


if __name__ == "__main__":
    main()
