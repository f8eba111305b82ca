#!/usr/bin/env bash
# Installs what sedem needs beyond Rust on Debian: the NetCDF C library
# (with HDF5) for fields.nc; xarray + netCDF4 for the xarray client test and
# examples/plot_porosity.py (matplotlib); the IOOS compliance checker for
# the CF test of fields.nc; VTK's Python reader for the ParaView frames'
# test and examples/render_particles.py; Open MPI (and libclang, for the
# `mpi` crate's bindings) for `mpirun -n P sedem run`.
set -euo pipefail
as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi; }
if ! dpkg -s libnetcdf-dev pkg-config openmpi-bin libopenmpi-dev libclang-dev >/dev/null 2>&1; then
  as_root apt-get update -qq
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq libnetcdf-dev pkg-config openmpi-bin libopenmpi-dev libclang-dev
fi
python3 -c "import xarray, netCDF4, matplotlib, compliance_checker, vtk" 2>/dev/null ||
  python3 -m pip install -q xarray netCDF4 matplotlib compliance-checker vtk
