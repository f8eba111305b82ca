"""Plot the porosity profile of a sedem run over time, straight from xarray.

    python3 examples/plot_porosity.py out/filtration/fields.nc porosity.png
"""

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import xarray as xr

ds = xr.open_dataset(sys.argv[1])
fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.5), width_ratios=[3, 2])
ds.porosity_profile.plot(ax=left, x="elapsed", y="z_profile", cmap="viridis", vmin=0.0, vmax=1.0)
left.set_title("porosity profile (slabs of d/10)")
for k in range(0, len(ds.time), max(1, len(ds.time) // 4)):
    slice_k = ds.porosity_profile.isel(time=k)
    slice_k.plot(ax=right, y="z_profile", label=f"t = {float(slice_k.elapsed):.2f} s")
right.set_xlim(0.0, 1.05)
right.set_title("profiles")
right.legend(fontsize=8)
fig.suptitle(f"{ds.attrs['title']} ({ds.attrs['coupling']})", fontsize=9)
fig.tight_layout()
fig.savefig(sys.argv[2] if len(sys.argv) > 2 else "porosity.png", dpi=110)
