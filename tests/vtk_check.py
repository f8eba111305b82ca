"""Reads a run's ParaView frames with VTK's own XML readers and checks them
against the run's other outputs: the last particle frame holds
final_state.csv (ids, diameters, materials, centres, velocities, first
contacts), the collections list one frame per series.csv row at its time,
and the last fluid frame holds the porosity of fields.nc's last slice.

    python3 tests/vtk_check.py RUN_DIR
"""

import csv
import math
import sys
import xml.etree.ElementTree as ET

import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy


def frames(run_dir, name):
    root = ET.parse(f"{run_dir}/{name}.pvd").getroot()
    return [(float(d.get("timestep")), f"{run_dir}/{d.get('file')}") for d in root.iter("DataSet")]


def read(path, reader):
    reader.SetFileName(path)
    reader.Update()
    return reader.GetOutput()


def check(run_dir):
    with open(f"{run_dir}/series.csv") as f:
        times = [float(row["time_s"]) for row in csv.DictReader(f)]
    particles = frames(run_dir, "particles")
    same_times = lambda listed: len(listed) == len(times) and all(
        math.isclose(t, u, rel_tol=1e-11, abs_tol=1e-300) for (t, _), u in zip(listed, times))
    assert same_times(particles), "particles.pvd does not list the output times"
    grid = read(particles[-1][1], vtk.vtkXMLUnstructuredGridReader())
    points = vtk_to_numpy(grid.GetPoints().GetData())
    data = grid.GetPointData()
    array = lambda name: vtk_to_numpy(data.GetArray(name))
    with open(f"{run_dir}/final_state.csv") as f:
        final = list(csv.DictReader(f))
    assert grid.GetNumberOfPoints() == len(final) == grid.GetNumberOfCells()
    ids, diameters, materials = array("id"), array("diameter"), array("material")
    velocity, first = array("velocity"), array("first_contact")
    for k, row in enumerate(final):
        assert ids[k] == int(row["id"]) and materials[k] == int(row["material"]), f"particle {k}"
        close = lambda a, b, tol: math.isclose(a, b, rel_tol=tol, abs_tol=1e-300) or (math.isnan(a) and math.isnan(b))
        assert close(diameters[k], 2.0 * float(row["radius_m"]), 1e-12), f"diameter of {k}"
        for a, axis in enumerate("xyz"):
            assert close(points[k][a], float(row[f"{axis}_m"]), 1e-14), f"{axis} of {k}"
            assert abs(velocity[k][a] - float(row[f"v{axis}_m_s"])) <= 1e-8 * abs(float(row[f"v{axis}_m_s"])) + 1e-300, f"v{axis} of {k}"
        assert close(first[k], float(row["first_contact_s"]), 1e-11), f"first contact of {k}"
    coordination = array("coordination")
    assert coordination.min() >= 0 and array("contact_force").shape == (len(final), 3)
    assert array("angular_velocity").shape == (len(final), 3)

    fluid = frames(run_dir, "fluid")
    assert same_times(fluid), "fluid.pvd does not list the output times"
    image = read(fluid[-1][1], vtk.vtkXMLImageDataReader())
    porosity = vtk_to_numpy(image.GetCellData().GetArray("porosity"))
    import xarray as xr

    ds = xr.open_dataset(f"{run_dir}/fields.nc")
    want = ds.porosity.isel(time=-1).values.ravel()
    assert np.array_equal(porosity, want), "the fluid frame's porosity is not fields.nc's"
    pressure = vtk_to_numpy(image.GetCellData().GetArray("pressure"))
    assert np.array_equal(pressure, ds.pressure.isel(time=-1).values.ravel())
    nx, ny, nz = (len(ds[a]) for a in ("x", "y", "z"))
    assert image.GetDimensions() == (nx + 1, ny + 1, nz + 1)
    print(f"vtk check passed: {len(particles)} frames, {len(final)} particles, {porosity.size} cells, "
          f"mean coordination {coordination.mean():.2f}")


if __name__ == "__main__":
    check(sys.argv[1])
