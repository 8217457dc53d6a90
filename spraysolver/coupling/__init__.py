"""Two-way coupling of gas and parcels: interpolation gas -> parcels, deposition parcels -> gas.

Both sides take the grid as one ``Geometry`` bundle (``spraysolver.grid``, ``Grid.geometry``:
``x0, y0, inv_dx, inv_dy, gx, gy, nx, ny``), with ``inv_dy = 0`` meaning 1D (the parcels'
``y`` is then ignored and everything goes to the single row ``gy = 0``), as in the
finite-volume kernels. The registries are in ``coupling.models`` (importing this package
loads no kernel).
"""
