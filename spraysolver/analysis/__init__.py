"""Analysis of spraysolver's output files: the campaign convergence analysis
(``convergence``, behind ``spraysolver campaign report``), the field plots
(``plot_fields``), and opening the files of a run as one dataset (``outputs``).

These modules read the netCDF files only (xarray, numpy, scipy, matplotlib) and import
nothing else from spraysolver: the file format is the interface, and using only the files
proves that they are self-describing (``tests/unit/test_convergence_analysis.py`` and
``tests/system/test_postprocess.py`` check the imports).
``postprocess/*.py`` are command-line front ends over them.
"""
