"""Figures as a notebook user meets them: a matplotlib Figure back, the backend and pyplot left alone."""

import control
import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

from apt_design.models import paper_sim_fsm
from apt_design.report.figures import loop_figure, save_figure
from apt_design.report.robust_figures import dscale_figure, mu_iterations_figure, weighted_loop_figure
from apt_design.synth.weights import PAPER_WEIGHTS_SIM


@pytest.fixture
def notebook_backend():
    # a notebook has its own backend and pyplot state; "svg" stands in for the inline one
    import matplotlib.pyplot as plt

    before = matplotlib.get_backend()
    matplotlib.use("svg")
    yield plt
    matplotlib.use(before)


def _cases():
    G = control.ss(paper_sim_fsm().linear)
    K = control.ss(control.tf([0.0052, 23.0], [1.0, 0.0]))
    w = np.logspace(1, 4, 30)
    return {
        "loop": lambda: loop_figure(G, K, 1.5e-4, title="PI"),
        "mu": lambda: mu_iterations_figure(w, [np.linspace(1.2, 1.0, 30), np.linspace(1.0, 0.9, 30)]),
        "dscales": lambda: dscale_figure([w], [(np.ones((30, 1)), [control.tf([1.0], [1.0])])]),
        "weighted": lambda: weighted_loop_figure(G, K, PAPER_WEIGHTS_SIM, 2.5),
    }


@pytest.mark.parametrize("name", sorted(_cases()))
def test_figure_functions_return_a_figure_and_leave_the_backend(notebook_backend, name, tmp_path):
    plt = notebook_backend
    open_before = plt.get_fignums()
    fig = _cases()[name]()
    assert isinstance(fig, Figure)
    assert fig.axes, "the figure has axes"
    assert matplotlib.get_backend() == "svg"
    assert plt.get_fignums() == open_before  # nothing registered with pyplot
    p = save_figure(fig, tmp_path / f"{name}.png")
    assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
