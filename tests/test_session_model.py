"""The storyline session model: calibrated on synthetic kitchen sessions; task durations."""
from __future__ import annotations

import numpy as np
import pytest

from ltlkit.errors import ConfigError, DataError
from ltlkit.neural.data.tasks import TASKS
from ltlkit.neural.session_model import calibrate_session, synthetic_sessions


def test_synthetic_sessions_are_the_kitchen_datasets_text_side():
    from ltlkit.neural.data.kitchen import DatasetConfig, KitchenDataset

    data = KitchenDataset.build(30, 3, config=DatasetConfig(version=1))
    sessions = synthetic_sessions(30, 3, split="all")
    assert [t for s in sessions for t in s] == [(s.instruction, s.task) for s in data.samples]
    train = synthetic_sessions(30, 3)
    assert {x for s in train for x in s} <= {x for s in sessions for x in s}
    assert synthetic_sessions(30, 3) == train  # deterministic from the seed
    with pytest.raises(ConfigError, match="split"):
        synthetic_sessions(10, split="dev")


def test_calibration_counts_moves():
    labels = [t.label for t in TASKS]
    sessions = [[("a", labels[0]), ("b", labels[0]), ("c", labels[1]), ("d", labels[3])],
                [("e", labels[5]), ("f", labels[5]), ("g", labels[4])]]
    cal = calibrate_session(sessions, smoothing=0.0)
    assert cal.transitions == 5 and cal.sessions == 2
    assert (cal.stay, cal.advance, cal.back) == pytest.approx((2 / 5, 2 / 5, 1 / 5))
    assert cal.decay == pytest.approx(1 - 1 / 1.5)  # jumps 1 and 2: mean 1.5
    real = calibrate_session(synthetic_sessions())
    assert 0.3 < real.stay < 0.7 and real.back < 0.01 and real.decay < 0.1
    assert sum(real.params()[k] for k in ("stay", "advance", "back")) == pytest.approx(1)
    with pytest.raises(DataError, match="no consecutive"):
        calibrate_session([[("x", labels[0])]])


def test_a_long_gap_makes_advancing_likelier():
    pytest.importorskip("sentence_transformers")
    from ltlkit.neural.data.embeddings import Embedder
    from ltlkit.neural.intent import IntentClassifier, SessionContext

    clf = IntentClassifier(Embedder(progress=False), duration_s=10.0)
    texts = ["pick up the onion", "now do it again"]
    i = [t.label for t in TASKS].index("PickUpOnion")
    short = clf.predict(texts, SessionContext(), start_ms=[0, 2_000])[1].scores
    long = clf.predict(texts, SessionContext(), start_ms=[0, 90_000])[1].scores
    assert long[i] < short[i] and long[i + 1:].sum() > short[i + 1:].sum()
    fixed = IntentClassifier(clf.embedder)  # no duration_s: the gap is not read
    np.testing.assert_allclose(fixed.predict(texts, "session", start_ms=[0, 2_000])[1].scores,
                               fixed.predict(texts, "session", start_ms=[0, 90_000])[1].scores)
    with pytest.raises(ConfigError, match="duration_s"):
        IntentClassifier(clf.embedder, duration_s=0)
