"""Preprocessing on hand-computed arrays."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.preprocess import (
    EPS,
    TrajectoryScaler,
    displacements,
    fit_length,
    fit_trajectory,
    from_displacements,
    normalize_gesture,
    preprocess_gesture,
    smooth_gesture,
)


def frame(*joints):
    """One frame (1, J, 3) from (x, y, confidence) triples."""
    return np.array([list(joints)], dtype=float)


def test_normalize_gesture_by_hand():
    # joints (0, 0) and (2, 0): mean (1, 0); deviations (+-1, 0): var = (1+1+0+0)/4 = 0.5
    out = normalize_gesture(frame((0, 0, 1.0), (2, 0, 0.5)))
    s = 1 / (np.sqrt(0.5) + EPS)
    np.testing.assert_allclose(out[0, :, :2], [[-s, 0], [s, 0]], rtol=1e-6)
    np.testing.assert_allclose(out[0, :, 2], [1.0, 0.5])  # confidence kept


def test_normalize_ignores_invisible_joints_and_zeroes_them():
    out = normalize_gesture(frame((0, 0, 1), (2, 0, 1), (100, 100, 0)))
    s = 1 / (np.sqrt(0.5) + EPS)
    np.testing.assert_allclose(out[0, :, :2], [[-s, 0], [s, 0], [0, 0]], rtol=1e-6)


def test_normalize_constant_frame_stays_finite():
    out = normalize_gesture(frame((3, 3, 1), (3, 3, 1)))
    assert np.all(out[..., :2] == 0) and np.isfinite(out).all()


def test_normalize_is_per_frame():
    g = np.concatenate([frame((0, 0, 1), (2, 0, 1)), frame((10, 10, 1), (10, 14, 1))])
    out = normalize_gesture(g)
    # second frame: mean (10, 12); deviations (0, -2), (0, 2); var = 8/4 = 2
    s = 2 / (np.sqrt(2) + EPS)
    np.testing.assert_allclose(out[1, :, :2], [[0, -s], [0, s]], rtol=1e-6)


def test_savgol_keeps_quadratic_motion_and_confidence():
    t = np.arange(9, dtype=float)
    g = np.zeros((9, 2, 3))
    g[:, 0, 0], g[:, 0, 1], g[:, :, 2] = t**2, 3 * t, 0.7
    np.testing.assert_allclose(smooth_gesture(g), g, atol=1e-4)


def test_savgol_removes_alternating_noise():
    g = np.zeros((11, 1, 3))
    g[:, 0, 0] = np.where(np.arange(11) % 2, 1.0, -1.0)
    assert np.abs(smooth_gesture(g)[2:-2, 0, 0]).max() < 0.5


def test_savgol_short_gesture():
    g = np.array([[[0.0, 0.0, 1.0]], [[1.0, 1.0, 1.0]]])
    np.testing.assert_allclose(smooth_gesture(g), g)  # too short: unchanged


@pytest.mark.parametrize("kwargs", [{"window": 4}, {"window": 1}, {"window": 5, "polyorder": 5}])
def test_savgol_bad_options(kwargs):
    with pytest.raises(ConfigError, match="Savitzky-Golay"):
        smooth_gesture(np.zeros((10, 2, 3)), **kwargs)


def test_fit_length_pad_resample_truncate():
    x = np.arange(5.0)
    out, mask = fit_length(x[:2], 4)
    np.testing.assert_array_equal(out, [0, 1, 0, 0])
    np.testing.assert_array_equal(mask, [True, True, False, False])
    out, mask = fit_length(x, 3)
    np.testing.assert_array_equal(out, [0, 2, 4])
    assert mask.all()
    out, _ = fit_length(x, 3, long="truncate")
    np.testing.assert_array_equal(out, [0, 1, 2])


def test_preprocess_gesture_shapes():
    rng = np.random.default_rng(0)
    g = rng.uniform(0, 1, (12, 18, 3))
    out, mask = preprocess_gesture(g)
    assert out.shape == (30, 18, 3) and out.dtype == np.float32
    assert mask.sum() == 12 and not out[12:].any()


@pytest.mark.parametrize("bad", [np.zeros((0, 18, 3)), np.zeros((5, 18, 2)), np.zeros((18, 3)),
                                 np.full((2, 18, 3), np.nan)])
def test_gesture_validation(bad):
    with pytest.raises(DataError, match="gesture"):
        normalize_gesture(bad)


def test_displacements_by_hand_and_round_trip():
    p = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 2.0]])
    d = displacements(p)
    np.testing.assert_array_equal(d, [[0, 0], [1, 0], [0, 2]])
    np.testing.assert_allclose(from_displacements(d, p[0]), p)
    batch = np.stack([p, p + 5])
    np.testing.assert_allclose(from_displacements(displacements(batch), batch[:, 0]), batch)


def test_fit_trajectory_pads_by_holding_last_point():
    p = np.array([[0.0, 0.0], [1.0, 1.0]])
    out, mask = fit_trajectory(p, 4)
    np.testing.assert_array_equal(out, [[0, 0], [1, 1], [1, 1], [1, 1]])
    np.testing.assert_array_equal(mask, [True, True, False, False])
    out, mask = fit_trajectory(np.arange(12.0).reshape(6, 2), 3)
    np.testing.assert_array_equal(out, [[0, 1], [2, 3], [4, 5]])
    assert mask.all()


def test_scaler_by_hand(tmp_path):
    d = np.array([[[0.0, -2.0], [2.0, 2.0], [99.0, 99.0]]])  # (1, 3, 2); last step padded
    mask = np.array([[True, True, False]])
    sc = TrajectoryScaler.fit(d, mask)
    assert sc.lo == (0.0, -2.0) and sc.hi == (2.0, 2.0)
    np.testing.assert_allclose(sc.transform([[1.0, 0.0], [2.0, 2.0], [0.0, -2.0]]),
                               [[0, 0], [1, 1], [-1, -1]])
    np.testing.assert_allclose(sc.inverse(sc.transform(d[0, :2])), d[0, :2])
    back = TrajectoryScaler.load(sc.save(tmp_path / "s.json"))
    assert back == sc
    assert json.loads((tmp_path / "s.json").read_text())["kind"] == "minmax"


def test_scaler_maps_back_to_workspace():
    p = np.array([[[0.1, 0.1], [0.2, 0.15], [0.4, 0.3]]])
    d = displacements(p)
    sc = TrajectoryScaler.fit(d, feature_range=(0.0, 1.0))
    np.testing.assert_allclose(sc.to_absolute(sc.transform(d), p[:, 0]), p)


def test_scaler_constant_axis():
    sc = TrajectoryScaler.fit(np.zeros((1, 3, 2)))
    np.testing.assert_allclose(sc.inverse(sc.transform(np.zeros((3, 2)))), 0)


@pytest.mark.parametrize("text, message", [
    ("{", "cannot read"), ('{"lo": [0]}', "malformed"), ('{"lo": [1], "hi": [0]}', "malformed"),
])
def test_scaler_load_errors(tmp_path, text, message):
    path = tmp_path / "bad.json"
    path.write_text(text)
    with pytest.raises(DataError, match=message):
        TrajectoryScaler.load(path)


def test_scaler_validation():
    with pytest.raises(ConfigError, match="hi >= lo"):
        TrajectoryScaler((1.0,), (0.0,))
    with pytest.raises(DataError, match="no unmasked"):
        TrajectoryScaler.fit(np.zeros((1, 2, 2)), np.zeros((1, 2), bool))
