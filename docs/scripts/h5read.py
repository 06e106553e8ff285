"""Reading a plumesph snapshot with h5dump (the HDF5 tools .ci/run installs), for the scripts here
that need no h5py. Import it from a script in this folder: `from h5read import dataset, time_of`."""
import re, subprocess


def dataset(path, name):
    """The values of dataset NAME of snapshot PATH, flattened, at full double precision."""
    out = subprocess.run(["h5dump", "-d", name, "-y", "-w", "0", "-m", "%.17g", path],
                         capture_output=True, text=True, check=True).stdout
    body = out.split("DATA {", 1)[1].rsplit("}", 2)[0]
    return [float(v) for v in re.findall(r"[-+0-9.eE]+", body)]


def time_of(path):
    """The snapshot's `time` attribute."""
    out = subprocess.run(["h5dump", "-a", "time", path], capture_output=True, text=True, check=True).stdout
    return float(re.search(r"\(0\): ([-+0-9.eE]+)", out).group(1))
