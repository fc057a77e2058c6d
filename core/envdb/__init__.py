"""Envelope database of seed 001 (Fig. 1), generic over the aircraft: reachable sets solved offline
for a lattice of flight conditions and damages, interpolated on-line.

store       the Zarr store of solved cases (value functions, signed distances, size metrics)
build       the resumable Dask build of a case list with any case function
interpolate the reader: polynomial weights over the lattice, interpolated fields and metrics

The Citation's cases and its database are in core/citation (cases.py, database.py).
"""
