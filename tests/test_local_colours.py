"""Local colour histograms (`local_colours.py`) on synthetic line samples with known colours."""

from __future__ import annotations

import numpy as np

from tcidm_core.perception.solve.colour_model import ColourModel
from tcidm_core.perception.solve.local_colours import LocalColours, bilinear_corners

BINS = 16
GREY, BLUE, WHITE = (60, 60, 60), (20, 30, 120), (230, 230, 230)


def _lines(y: int, n: int = 40, half: int = 6) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal lines at row `y`, contour at x = 20 (inside left): sample positions (n, K, 2),
    the model's own mask at them (n, K) and the offsets (K,) px along the outward normal +x."""
    k = np.arange(-half, half + 1, dtype=float)
    pos = np.zeros((n, k.size, 2))
    pos[..., 0] = 20.0 + k[None, :]
    pos[..., 1] = y + np.arange(n)[:, None] % 4
    return pos, np.broadcast_to((k <= 0).astype(float), (n, k.size)).copy(), k


def _image() -> np.ndarray:
    """Rows 0-9: a grey body left of x = 20 on blue; rows 20-29: a white body on grey."""
    rgb = np.zeros((30, 40, 3), np.uint8)
    rgb[:10, :20], rgb[:10, 20:] = GREY, BLUE
    rgb[20:, :20], rgb[20:, 20:] = WHITE, GREY
    return rgb


def _models() -> tuple[np.ndarray, ColourModel, np.ndarray, LocalColours]:
    """The image, its global model (left half against right), its bin image and empty local
    histograms."""
    rgb = _image()
    colours = ColourModel.from_mask(rgb, np.arange(40)[None, :].repeat(30, 0) < 20, 40.0, BINS)
    return rgb, colours, colours.bin_image(rgb), LocalColours(BINS, reach_px=5.0)


def test_a_body_read_in_its_own_histograms_separates_colours_the_global_model_confuses() -> None:
    rgb, colours, bins, local = _models()
    pos_a, model, k = _lines(2)
    pos_b, _, _ = _lines(22)
    slots_a, slots_b = np.zeros(40, int), np.ones(40, int)
    local.learn(bins, pos_a, model, slots_a, k, rate=0.1)
    local.learn(bins, pos_b, model, slots_b, k, rate=0.1)
    # Grey is the grey body's colour and the white body's surroundings: the global model
    # cannot tell, the grey body's own histograms can.
    glob = colours.posterior(rgb)[2, 10]
    P_a = local.posterior(bins, pos_a, slots_a, colours, global_weight=0.1)
    P_b = local.posterior(bins, pos_b, slots_b, colours, global_weight=0.1)
    assert 0.3 < glob < 0.7
    assert P_a[:, k < -1].min() > 0.85 and P_a[:, k > 1].max() < 0.15
    assert P_b[:, k < -1].min() > 0.85 and P_b[:, k > 1].max() < 0.15


def test_an_unseen_slot_reads_the_global_model_or_even_odds_without_one() -> None:
    rgb, colours, bins, local = _models()
    pos, _, _ = _lines(2)
    slots = np.full(40, 7)
    P = local.posterior(bins, pos, slots, colours, global_weight=1.0)
    expected = colours.posterior(rgb)[2, np.rint(pos[0, :, 0]).astype(int)]
    np.testing.assert_allclose(P[0], expected, atol=1e-3)
    np.testing.assert_allclose(local.posterior(bins, pos, slots, None, 1.0), 0.5, atol=1e-6)


def test_lazy_forgetting_equals_exponential_blending() -> None:
    rng = np.random.default_rng(0)
    local = LocalColours(BINS, reach_px=5.0)
    k = np.array([-3.0, -2.0, 2.0, 3.0])
    model = np.array([[1.0, 1.0, 0.0, 0.0]]).repeat(50, 0)
    expected = np.zeros(BINS**3)
    for step, rate in enumerate([0.5, 0.1, 0.1, 0.3] + [0.1] * 600):
        bins = rng.integers(0, BINS**3, (20, 20))
        pos = rng.uniform(0, 19, (50, 4, 2))
        local.learn(bins, pos, model, np.zeros(50, int), k, rate)
        px = np.rint(pos).astype(int)
        inside = bins[px[..., 1], px[..., 0]][:, :2].ravel()
        new = np.bincount(inside, minlength=BINS**3) / inside.size
        expected = new if step == 0 else (1 - rate) * expected + rate * new
    h = local.histogram(0, inside=True)
    assert h is not None and local.histogram(1, inside=True) is None
    np.testing.assert_allclose(h, expected, atol=1e-6)
    np.testing.assert_allclose(h.sum(), 1.0, atol=1e-4)


def test_bilinear_corners_weigh_the_four_neighbours() -> None:
    corners, weights = bilinear_corners(np.array([[2.25, 3.5], [0.0, 0.0], [9.0, 4.0]]), (5, 10))
    np.testing.assert_array_equal(corners[0], [[2, 3], [3, 3], [2, 4], [3, 4]])
    np.testing.assert_allclose(weights[0], [0.375, 0.125, 0.375, 0.125])
    np.testing.assert_allclose(weights.sum(-1), 1.0)
    # The last row and column are reached from inside the image.
    assert corners[2].max(0).tolist() == [9, 4] and weights[2, 3] == 1.0
