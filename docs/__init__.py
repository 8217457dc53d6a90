"""The documentation, installed with spraysolver as the data-only package ``spraysolver.docs``
(``python -c "import spraysolver.docs as d; print(d.__path__[0])"`` prints where it is)."""
