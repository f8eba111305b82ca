"""Render a sedem run's last ParaView frame headless: the particles, coloured
by their speed, over the porosity field, in a vertical slice of the box.

    python3 examples/render_particles.py out/cake_growth picture.png

Reads `particles.pvd` and `fluid.pvd` (written with `[output] vtk = true`)
with VTK's own readers and draws with matplotlib (no display needed).
"""

import sys
import xml.etree.ElementTree as ET

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import vtk
from matplotlib.collections import EllipseCollection
from vtk.util.numpy_support import vtk_to_numpy

run = sys.argv[1]
out = sys.argv[2] if len(sys.argv) > 2 else "particles.png"


def last_frame(name):
    frames = list(ET.parse(f"{run}/{name}.pvd").getroot().iter("DataSet"))
    return float(frames[-1].get("timestep")), f"{run}/{frames[-1].get('file')}"


time, particle_file = last_frame("particles")
reader = vtk.vtkXMLUnstructuredGridReader()
reader.SetFileName(particle_file)
reader.Update()
grid = reader.GetOutput()
centres = vtk_to_numpy(grid.GetPoints().GetData())
diameters = vtk_to_numpy(grid.GetPointData().GetArray("diameter"))
speeds = np.linalg.norm(vtk_to_numpy(grid.GetPointData().GetArray("velocity")), axis=1)

fig, ax = plt.subplots(figsize=(4.6, 7.5))
try:
    _, fluid_file = last_frame("fluid")
except FileNotFoundError:
    fluid_file = None  # a run without a grid: the particles alone
if fluid_file:
    image_reader = vtk.vtkXMLImageDataReader()
    image_reader.SetFileName(fluid_file)
    image_reader.Update()
    image = image_reader.GetOutput()
    nx, ny, nz = (n - 1 for n in image.GetDimensions())
    (ox, oy, oz), (hx, hy, hz) = image.GetOrigin(), image.GetSpacing()
    porosity = vtk_to_numpy(image.GetCellData().GetArray("porosity")).reshape(nz, ny, nx).mean(axis=1)
    field = ax.imshow(porosity, origin="lower", extent=(ox, ox + nx * hx, oz, oz + nz * hz), cmap="Greys_r",
                      vmin=0.3, vmax=1.0, aspect="equal")
    fig.colorbar(field, ax=ax, shrink=0.8, orientation="horizontal", pad=0.08, label="cell porosity (mean over y)")
else:
    ax.set_aspect("equal")
order = np.argsort(centres[:, 1])
discs = EllipseCollection(diameters[order], diameters[order], np.zeros(len(order)), units="xy",
                          offsets=centres[order][:, [0, 2]], offset_transform=ax.transData,
                          array=speeds[order] * 1e3, cmap="plasma", edgecolor="none", alpha=0.9)
# A few fast particles (fed ones, a rearranging cake) would take the scale.
discs.set_clim(0.0, np.percentile(speeds, 98) * 1e3)
ax.add_collection(discs)
if not fluid_file:
    ax.autoscale_view()
fig.colorbar(discs, ax=ax, shrink=0.6, pad=0.03, label="particle speed (mm/s)")
ax.set_xlabel("x (m)")
ax.set_ylabel("z (m)")
ax.set_title(f"t = {time:.3f} s: {len(speeds)} particles", fontsize=9)
fig.tight_layout()
fig.savefig(out, dpi=110)
print(f"wrote {out}")
