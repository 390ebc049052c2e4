"""Host-side input/output: HDF5 run files, plots, progress bars."""
