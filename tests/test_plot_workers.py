"""The plot worker's fork: the copy draws the second share, its PNGs are the in-process ones, and an
OSError or a death in the copy reaches the parent (the same error, or its figures drawn here)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from swarm_mj.plot import plot_workers
from swarm_mj.plot.plots import PLOT_NAMES, write_plots
from tests.test_plots import _log, _obstacles

needs_fork = pytest.mark.skipif(not hasattr(os, "fork") or len(os.sched_getaffinity(0)) < 2,
                                reason="the worker forks only with fork() and two cores")


def _nothing_drawn_here(monkeypatch) -> None:
    """What PlotWorkers.finish would draw in this process fails the test: the worker drew it all."""
    from swarm_mj.plot import plots

    def fail(**kwargs):
        raise AssertionError(f"drawn in the test process: {kwargs.get('only')}")

    monkeypatch.setattr(plots, "write_plots", fail)


def _kwargs() -> dict:
    return {"log": _log(3), "obstacles": _obstacles(), "start": np.zeros(3), "goal": np.array([12.0, 0.0, 2.0]),
            "title": "test"}


@needs_fork
def test_the_forked_half_is_the_second_share_and_draws_the_same_pngs(tmp_path: Path, monkeypatch) -> None:
    mine, theirs = plot_workers._halves(list(PLOT_NAMES))
    assert sorted(theirs) == sorted(plot_workers.SHARES[1]) and sorted(mine + theirs) == sorted(PLOT_NAMES)
    here, there = tmp_path / "here", tmp_path / "there"
    write_plots(out_dir=here, **_kwargs())
    there.mkdir()
    _nothing_drawn_here(monkeypatch)
    with plot_workers.PlotWorkers() as w:
        w.submit(there, _kwargs())
        paths = w.finish()
    assert sorted(p.name for p in paths) == sorted(PLOT_NAMES)
    for name in PLOT_NAMES:
        a, b = (np.asarray(Image.open(folder / name)) for folder in (here, there))
        assert a.shape == (600, 800, 4) and np.array_equal(a, b), name


@needs_fork
def test_a_worker_given_one_share_draws_it_itself_without_forking():
    """`PlotWorkers(n=2)` hands each worker one share: forking a copy to draw all of it would be a
    process for nothing."""
    for share in plot_workers.SHARES:
        assert plot_workers._halves(list(share)) == (list(share), [])


@needs_fork
def test_an_oserror_in_the_forked_half_is_raised_here(tmp_path: Path, monkeypatch) -> None:
    (tmp_path / "clearance.png").mkdir()  # the copy's figure cannot be written
    _nothing_drawn_here(monkeypatch)  # the OSError is the copy's, passed on, not this process's own
    with plot_workers.PlotWorkers() as w:
        w.submit(tmp_path, _kwargs())
        with pytest.raises(IsADirectoryError):
            w.finish()


@needs_fork
def test_a_forked_copy_that_dies_leaves_its_figures_to_the_parent(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.setattr(plot_workers, "_draw", lambda out, only, kwargs: os._exit(3))  # the copy dies at once
    child = plot_workers._fork_drawer(str(tmp_path), ["distances.png"], _kwargs())
    assert child is not None
    reply = plot_workers._child_reply(child)
    assert reply["ok"] == [] and "error" in reply
    merged = plot_workers._merge({"ok": [str(tmp_path / "trajectory.png")]}, reply)
    assert merged["ok"] == [str(tmp_path / "trajectory.png")] and "error" in merged
    assert not list(tmp_path.iterdir())  # nothing drawn: PlotWorkers.finish draws distances.png here
