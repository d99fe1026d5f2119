"""The fitting machinery on an analytic model, and the data file checks."""

import numpy as np
import pytest

from dolfinx_leuko.fit import Data, least_squares_fit
from dolfinx_leuko.scene import SceneError


def test_least_squares_recovers_a_relaxation_with_honest_errors():
    """L(t) = L∞ − (L∞ − L0) exp(−t/τ) with 2 % noise: (L∞, τ) recovered within 3 standard
    errors from a start 2× off; a parameter the data do not see is flagged."""
    rng = np.random.default_rng(7)
    t = np.linspace(0.0, 3.0, 40)
    truth = np.array([4.0, 0.8])

    def model(theta, t=t):
        return theta[0] - (theta[0] - 2.0) * np.exp(-t / theta[1])

    data = model(truth) * (1 + 0.02 * rng.standard_normal(t.size))
    res = least_squares_fit(lambda th: (model(th) - data) / data, ["L_inf", "tau"],
                            truth * 2.0, np.array([0.1, 0.01]), np.array([100.0, 100.0]))
    rel = np.abs(res.estimate / truth - 1)
    assert np.all(rel < 3 * res.relative_error) and np.all(rel < 0.05)
    assert all(res.identifiable)
    # a third parameter with (almost) no effect: its standard error is large
    res = least_squares_fit(
        lambda th: (model(th[:2]) * (1 + 1e-6 * th[2]) - data) / data, ["L_inf", "tau", "x"],
        np.array([8.0, 1.6, 1.0]), np.array([0.1, 0.01, 0.1]), np.array([100.0, 100.0, 10.0]))
    assert res.identifiable[:2] == [True, True] and res.identifiable[2] is False


def test_data_file_checks(tmp_path):
    f = tmp_path / "d.csv"
    f.write_text("t_s,contact_length_um\n0,2.0\n0.5,2.2\n")
    d = Data.read(f)
    assert list(d.values) == ["contact_length_um"] and d.t[-1] == 0.5
    f.write_text("t_s,width\n0,2\n")
    with pytest.raises(SceneError, match="no observable column"):
        Data.read(f)
    f.write_text("t_s,shape_ratio\n0.5,0.7\n0.2,0.7\n")
    with pytest.raises(SceneError, match="must increase"):
        Data.read(f)
