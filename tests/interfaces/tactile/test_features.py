"""Feature maps checked against values computed by hand."""

from __future__ import annotations

import numpy as np
import pytest

from interfaces.tactile.features import FeatureExtractor, Flattener, MapStandardizer, extract_features


def test_shape_and_names() -> None:
    x = np.random.default_rng(0).random((3, 45, 11, 5))
    assert extract_features(x).shape == (3, 4, 11, 5)


def test_mean_max_std_by_hand() -> None:
    # one taxel over 4 frames: 1, 3, 5, 7 -> mean 4, max 7, population std sqrt(5)
    x = np.zeros((1, 4, 3, 2))
    x[0, :, 1, 0] = [1.0, 3.0, 5.0, 7.0]
    f = extract_features(x)
    assert f[0, 0, 1, 0] == pytest.approx(4.0)
    assert f[0, 1, 1, 0] == pytest.approx(7.0)
    assert f[0, 2, 1, 0] == pytest.approx(np.sqrt(5.0))
    assert f[0, 2, 0, 0] == 0.0


def test_gradient_wraps_across_the_seam() -> None:
    # mean map 4 rows x 3 cols with a single 2.0 at row 0, col 1
    x = np.zeros((1, 2, 4, 3))
    x[0, :, 0, 1] = 2.0
    g = extract_features(x)[0, 3]
    # row 3 is row 0's neighbour across the seam: g_r = (mu[0] - mu[2]) / 2 = 1
    assert g[3, 1] == pytest.approx(1.0)
    # row 1: g_r = (mu[2] - mu[0]) / 2 = -1 -> magnitude 1
    assert g[1, 1] == pytest.approx(1.0)
    # row 0, col 0: one-sided column difference mu[0,1] - mu[0,0] = 2
    assert g[0, 0] == pytest.approx(2.0)
    # row 0, col 1: central column difference (0 - 0) / 2 = 0, rows (0 - 0)/2 = 0
    assert g[0, 1] == pytest.approx(0.0)
    # row 0, col 2: one-sided mu[0,2] - mu[0,1] = -2
    assert g[0, 2] == pytest.approx(2.0)
    # row 2 does not touch row 0 (rows 1 and 3 are its neighbours)
    assert g[2, 1] == pytest.approx(0.0)


def test_gradient_is_rotation_equivariant() -> None:
    x = np.random.default_rng(1).random((2, 5, 11, 5))
    f = extract_features(x)
    f_rolled = extract_features(np.roll(x, 3, axis=2))
    np.testing.assert_allclose(f_rolled, np.roll(f, 3, axis=2))


@pytest.mark.parametrize(
    ("windows", "match"),
    [
        (np.zeros((2, 1, 11, 5)), r"at least 2 frames \(T >= 2\), got T=1"),
        (np.zeros((45, 11, 5)), r"shape \(n, T, rows, cols\), got shape \(45, 11, 5\)"),
        (np.full((1, 3, 11, 5), np.nan), r"NaN or inf \(first at index \(0, 0, 0, 0\)\)"),
        (np.array([[[[np.inf, 0.0]]] * 2]), r"NaN or inf"),
        ("abc", r"numeric array, got 'str'"),
    ],
)
def test_bad_input(windows: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        extract_features(windows)


def test_transformers() -> None:
    rng = np.random.default_rng(2)
    x = rng.random((6, 4, 11, 5))
    maps = FeatureExtractor().fit(x).transform(x)
    z = MapStandardizer().fit(maps).transform(maps)
    np.testing.assert_allclose(z.mean(axis=(0, 2, 3)), 0.0, atol=1e-12)
    np.testing.assert_allclose(z.std(axis=(0, 2, 3)), 1.0)
    assert Flattener().fit(z).transform(z).shape == (6, 220)
    with pytest.raises(ValueError, match=r"\(11, 4\) skin, expected \(11, 5\)"):
        FeatureExtractor().fit(x).transform(x[..., :4])
