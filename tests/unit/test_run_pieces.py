"""``threads.run_pieces``: every piece once, and no second thread for work too light to pay
for the hand-off (``grain``)."""

from __future__ import annotations

import threading

import pytest

from spraysolver.threads import LIGHT_CELLS, run_pieces, set_threads, thread_limit, threads


@pytest.fixture
def two_threads():
    if thread_limit() < 2:
        pytest.skip("numba may start only one thread here")
    before = threads()
    set_threads(2)
    yield
    set_threads(before)


def record(seen: list, first: int, end: int) -> None:
    seen.append((threading.get_ident(), first, end))


@pytest.mark.parametrize(("pieces", "grain"), [(10, 1), (10, 6), (10, 10), (10, 11), (1, 1)])
def test_every_piece_runs_once(two_threads, pieces, grain):
    seen: list = []
    run_pieces(record, pieces, seen, tasks_per_thread=3, grain=grain)
    covered = sorted(p for _, first, end in seen for p in range(first, end))
    assert covered == list(range(pieces))


@pytest.mark.parametrize("pieces", [LIGHT_CELLS - 1, 2 * LIGHT_CELLS - 1])
def test_work_below_two_grains_stays_on_the_calling_thread(two_threads, pieces):
    # fewer than 2 grains of pieces: one thread (this one), one range, no hand-off to pay
    seen: list = []
    run_pieces(record, pieces, seen, tasks_per_thread=4, grain=LIGHT_CELLS)
    assert seen == [(threading.get_ident(), 0, pieces)]


def test_two_grains_are_cut_for_two_threads(two_threads):
    # at two grains the work is cut into 2 threads x 4 ranges (which thread takes which
    # range depends on timing; the ranges do not)
    seen: list = []
    run_pieces(record, 2 * LIGHT_CELLS, seen, tasks_per_thread=4, grain=LIGHT_CELLS)
    ranges = sorted((first, end) for _, first, end in seen)
    assert ranges == [(k * LIGHT_CELLS // 4, (k + 1) * LIGHT_CELLS // 4) for k in range(8)]


@pytest.mark.parametrize("row_cells", [1, 100, 128, LIGHT_CELLS, LIGHT_CELLS + 1])
def test_light_rows_are_the_fewest_rows_that_hold_light_cells(row_cells):
    from spraysolver.threads import light_rows

    rows = light_rows(row_cells)
    assert rows * row_cells >= LIGHT_CELLS and (rows - 1) * row_cells < LIGHT_CELLS
