"""The page figures draw every series they are given: no method or curve is dropped for want of a colour."""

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
