"""The page figures draw every series they are given: no method or curve is dropped for want of a colour, and a censored median is drawn as a bound."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("matplotlib")


def test_the_learning_curves_draw_every_method_past_the_palette_and_tell_them_apart():
    from selfrescue_mj.viz import figures

    steps = np.geomspace(100, 1e5, 20)
    curves = {f"method {i}": {"env_steps": steps, "median": steps * 0 + 100 + i, "low": steps * 0 + 90, "high": steps * 0 + 110 + i}
              for i in range(len(figures.METHOD_COLORS) + 3)}  # the rover's comparison has 11 methods, the palette 8
    fig = figures.learning_by_steps(curves, "title", 1000)
    lines = [line for line in fig.axes[0].get_lines() if not line.get_label().startswith("_")]
    assert [line.get_label() for line in lines] == list(curves)
    assert len({(line.get_color(), line.get_linestyle()) for line in lines}) == len(curves)
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == list(curves)


def test_the_near_optimal_figure_draws_a_median_that_censored_seeds_enter_dotted():
    from selfrescue_mj.viz import figures

    values = {"paper": {"a": {"bottom_ratio": [1.0, 1.1, 9.7, 9.7, 9.7]}, "b": {"bottom_ratio": [1.0, 1.1, 1.2, 9.7, 9.7]}}}
    censored = {"paper": {"a": {"bottom_ratio": [False, False, True, True, True]}, "b": {"bottom_ratio": [False] * 3 + [True] * 2}}}
    fig = figures.near_optimal(values, {"bottom_ratio": 1.05}, "title", cap=2.0, censored=censored)
    bars = [c for c in fig.axes[0].collections if type(c).__name__ == "LineCollection"]
    styles = [c.get_linestyle()[0][1] is not None for c in bars]  # a dash pattern: dotted; None: solid
    assert styles == [True, False]  # a's median falls on a seed that never got out, b's on one that did
    texts = [t.get_text() for t in fig.axes[0].texts]
    assert "3 above\n(3 censored)" in texts and "2 above\n(2 censored)" in texts
