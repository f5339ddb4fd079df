"""Reading seabed sites: a grid file (GeoTIFF/COG, netCDF, XYZ points, NumPy) in metres, and
the scene for a site on it (``uwcover site``).

One module per job, each importing only those listed after it:

- :mod:`.writer`: the scene for a site: a square workspace on the grid, one ship, the
  heightfield obstacle (cropped to the site); :func:`~.writer.write_scene` never replaces a
  file unasked.
- :mod:`.read`: :func:`~.read.read_grid`, one entry for every format, and
  :func:`~.read.grid_extent`, a file's extent from its header alone.
- :mod:`.geotiff`, :mod:`.netcdf`, :mod:`.xyz`, :mod:`.arrays`: the readers, one per format;
  the raster ones read only the crop's window.
- :mod:`.crop`: crop boxes in a file's coordinates, and the box a site needs.
- :mod:`.project`: from a file's numbers to the engine's grid: sign, projection to metres,
  resampling, nodata and land.
- :mod:`.grid`: :class:`~.grid.Grid` and :class:`~.grid.Frame` (where the metric frame sits in
  the world), the triangulated surface between nodes, and the lazy imports of the ``site``
  extra.

What a seabed *is* (the closed solid under a grid, and a scene obstacle's grid) is
:mod:`uwcover.geometry.heightfield`, which reads its file through :func:`~.read.read_grid`.
This package sits below the geometry layer: it imports only the scene format, the errors
and the file helpers (pyproject.toml's import-linter contract).
"""
