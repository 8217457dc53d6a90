"""``spraysolver campaign report DIR``: the analysis of ``spraysolver.analysis.convergence``.

The analysis reads only ``campaign.nc`` and imports nothing from the solver; this verb
prints its table and the files it wrote.
"""

from __future__ import annotations

from pathlib import Path

from spraysolver.analysis import convergence
from spraysolver.case.errors import BadInput


def report(directory: Path, q: float, half_width: float | None) -> int:
    """Print the convergence table of ``directory`` and the files written; exit status.
    A metric that is NaN in every completed run is refused (exit 2, one line): there is
    no convergence to report for it."""
    from spraysolver.campaign.gather import undefined_metrics
    from spraysolver.campaign.jobs import CAMPAIGN_NC

    path = Path(directory) / CAMPAIGN_NC
    if path.is_file():
        try:
            undefined = undefined_metrics(path)
        except (OSError, ValueError):
            undefined = []  # the analysis reports an unreadable file in its own words
        if undefined:
            raise BadInput(path, "", f"metric {undefined[0]}; nothing to report for it")
    try:
        text, paths = convergence.report(directory, q, half_width)
    except convergence.InputError as err:
        raise BadInput(err.path, "", err.message) from None
    print(text)
    for path in paths:
        print(f"wrote {path}")
    return 0
