"""The figures drawn on a reused figure of their layout are the figures a new one gives."""
import io

import numpy as np

from pipeline.present import figures


def _png(builder, *args):
    buf = io.BytesIO()
    figures.save(builder(*args), buf)
    return buf.getvalue()


def _responses(scale, n_panels):
    t = np.linspace(0.0, 5.0, 501)
    curves = {"LQR": scale * np.exp(-t) * np.sin(3 * t), "Switched": scale * np.exp(-2 * t)}
    return [(f"panel {k}", "d_delta", curves) for k in range(n_panels)], t


def _sigma(seed):
    t = np.linspace(0.0, 2.0, 201)
    sigma = 1.0 + (np.random.default_rng(seed).random(t.size) > 0.5)
    return [("a", sigma), ("b", sigma[::-1])], t


def test_a_reused_response_figure_draws_what_a_new_one_does(monkeypatch):
    monkeypatch.setattr(figures, "_BLANKS", {})
    panels, t = _responses(1.0, 4)
    first = _png(figures.response_grid, panels, t, 4.0, "first")
    # another drawing on the same 2 × 2 layout: larger values, 3 panels (one hidden),
    # three curves (the colour cycle moves on)
    other, _ = _responses(50.0, 3)
    other[0][2]["third"] = np.cos(t)
    assert _png(figures.response_grid, other, t, 5.0, "other") != first
    assert _png(figures.response_grid, panels, t, 4.0, "first") == first


def test_a_reused_sigma_figure_draws_what_a_new_one_does(monkeypatch):
    monkeypatch.setattr(figures, "_BLANKS", {})
    first = _png(figures.sigma_grid, *_sigma(1), 2.0, "first")
    assert _png(figures.sigma_grid, *_sigma(2), 1.0, "other") != first
    assert _png(figures.sigma_grid, *_sigma(1), 2.0, "first") == first
