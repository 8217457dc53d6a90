"""A case: its schema, reading and checking it, and building the run's objects from it.

``schema`` (the typed tables) < ``errors`` (one-line refusals) < ``rules`` (several keys) <
``load`` (TOML, ``--set``, validation) < ``build`` (the physics objects) and ``docs`` (the
generated case reference). Everything but ``build`` is free of numba and the kernels, so
reading and checking a case compiles nothing; this ``__init__`` imports nothing.
"""
