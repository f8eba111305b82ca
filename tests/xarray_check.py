"""xarray as a client of sedem's fields.nc (run by tests/fields.rs).

    python3 tests/xarray_check.py RUN_DIR PRINTED_MEAN_POROSITY [EXPECTED_JSON]

Opens RUN_DIR/fields.nc with xarray.open_dataset as is and asserts the CF
layout (dims, coordinates, units, the time axis), that the volume-weighted
mean porosity of the last slice equals the value sedem printed, and that
porosity_profile integrates to the solid volume of the particles in
RUN_DIR/final_state.csv. With EXPECTED_JSON (every variable as sedem wrote
it), every variable must read back identical.
"""

import csv
import json
import math
import sys

import numpy as np
import xarray as xr


def check(run_dir, printed_mean, expected_path=None):
    ds = xr.open_dataset(f"{run_dir}/fields.nc")
    for dim in ("time", "z", "y", "x", "z_profile"):
        assert dim in ds.dims, f"missing dim {dim}"
        assert dim in ds.coords, f"missing coordinate variable {dim}"
        units = ds[dim].encoding.get("units", ds[dim].attrs.get("units"))
        assert units in ("m", "seconds since 2000-01-01 00:00:00"), f"{dim} has units {units}"
        assert "long_name" in ds[dim].attrs, f"{dim} has no long_name"
    for dim, axis in (("time", "T"), ("z", "Z"), ("y", "Y"), ("x", "X"), ("z_profile", "Z")):
        assert ds[dim].attrs["axis"] == axis, f"{dim} axis {ds[dim].attrs['axis']}"
    # CF time (datetimes from a nominal origin) and the same in plain seconds.
    assert ds.time.attrs["standard_name"] == "time" and ds.time.dtype.kind == "M"
    times = ds.elapsed.values
    assert "elapsed" in ds.coords and ds.elapsed.attrs["units"] == "s"
    assert times.dtype.kind == "f" and times[0] == 0.0 and np.all(np.diff(times) > 0), "time axis"
    since = (ds.time - ds.time[0]).values / np.timedelta64(1, "s")
    assert np.allclose(since, times, rtol=0, atol=1e-9), "time and elapsed disagree"
    assert ds.porosity_profile.plot is not None and "elapsed" in ds.porosity_profile.coords
    assert ds.porosity.dims == ("time", "z", "y", "x")
    assert ds.porosity_profile.dims == ("time", "z_profile")
    assert ds.attrs["Conventions"].startswith("CF-1."), ds.attrs["Conventions"]
    for key in ("source", "coupling", "case", "history"):
        assert key in ds.attrs, f"global attribute {key} missing"
    # Cell centres: uniform spacing, half a cell from the box.
    for axis in ("x", "y", "z"):
        c = ds[axis].values
        h = np.diff(c)
        assert np.allclose(h, h[0], rtol=1e-12) and math.isclose(c[0], 0.5 * h[0], rel_tol=1e-9, abs_tol=1e-15)

    # Volume-weighted mean porosity (cells are equal, so the weights are too).
    last = ds.porosity.isel(time=-1)
    volume = xr.ones_like(last) * float(np.prod([np.diff(ds[a].values)[0] for a in ("x", "y", "z")]))
    mean = float(last.weighted(volume).mean())
    assert math.isclose(mean, printed_mean, rel_tol=0, abs_tol=1e-11), f"mean porosity {mean} vs printed {printed_mean}"
    assert math.isclose(mean, float(ds.mean_porosity.isel(time=-1)), rel_tol=1e-13)

    # The profile integrates to the particles' solid volume.
    with open(f"{run_dir}/final_state.csv") as f:
        solid = sum(4.0 / 3.0 * math.pi * float(row["radius_m"]) ** 3 for row in csv.DictReader(f))
    dz = float(ds.z_profile.attrs["slab_thickness_m"])
    area = float(len(ds.x) * np.diff(ds.x.values)[0] * len(ds.y) * np.diff(ds.y.values)[0])
    integral = float(((1.0 - ds.porosity_profile.isel(time=-1)) * area * dz).sum())
    assert math.isclose(integral, solid, rel_tol=1e-9), f"profile holds {integral} m^3, particles {solid} m^3"

    if expected_path:
        ds = xr.open_dataset(f"{run_dir}/fields.nc", decode_times=False)
        with open(expected_path) as f:
            expected = json.load(f)
        for name, values in expected.items():
            got = ds[name].values
            want = np.array([np.nan if v is None else v for v in np.ravel(values)], dtype=float)
            assert got.size == want.size, f"{name}: {got.size} values, wrote {want.size}"
            assert np.array_equal(np.ravel(got), want, equal_nan=True), f"{name} differs from what sedem wrote"
        missing = set(ds.variables) - set(expected)
        assert not missing, f"variables not compared: {missing}"
    print(f"xarray check passed: {len(ds.time)} slices, mean porosity {mean:.12f}, profile {integral:.6e} m^3")


if __name__ == "__main__":
    check(sys.argv[1], float(sys.argv[2]), sys.argv[3] if len(sys.argv) > 3 else None)
