"""The example cases, installed with spraysolver as the data-only package ``spraysolver.cases``
(``spraysolver example`` lists them, ``spraysolver example NAME DIR`` copies one)."""
