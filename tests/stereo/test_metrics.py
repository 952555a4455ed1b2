import numpy as np
import pytest

from hpec.stereo.metrics import evaluate

NAN = np.nan


def test_middlebury_semantics():
    gt = np.array([[1.0, 2.0, 3.0, NAN], [5.0, 6.0, 7.0, 8.0]])
    d = np.array([[1.2, 4.5, NAN, 9.0], [5.0, 6.6, 7.0, NAN]])
    m = evaluate(d, gt)
    # known 7 pixels; valid estimates at 5 of them: errors 0.2, 2.5, 0.0, 0.6, 0.0
    assert m["known"] == 7
    assert m["density"] == pytest.approx(100 * 5 / 7)
    assert m["invalid"] == pytest.approx(100 * 2 / 7)
    assert m["bad2_valid"] == pytest.approx(100 * 1 / 5)
    assert m["bad2_total"] == pytest.approx(100 * 3 / 7)
    assert m["bad05_valid"] == pytest.approx(100 * 2 / 5)
    assert m["bad05_total"] == pytest.approx(100 * 4 / 7)
    assert m["avgerr"] == pytest.approx((0.2 + 2.5 + 0 + 0.6 + 0) / 5)


def test_bad_input():
    with pytest.raises(ValueError, match="same shape"):
        evaluate(np.zeros((2, 2)), np.zeros((2, 3)))
    with pytest.raises(ValueError, match="inf"):
        evaluate(np.full((2, 2), np.inf), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="no known pixel"):
        evaluate(np.zeros((2, 2)), np.full((2, 2), NAN))
