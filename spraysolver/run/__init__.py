"""A run of a case: the loop that drives a ``Simulation`` to its end time (``run.driver``)
and the handlers it calls at defined points: output files and run record
(``run.handlers``), and what the terminal shows (``run.display``)."""
