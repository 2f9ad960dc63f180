"""stepinfo-style figures on responses whose figures are known in closed form."""
import math

import numpy as np
import pytest

from gcs_tools.lab.metrics import step_info


def test_first_order_lag_figures():
    tau = 0.5
    t = np.linspace(0, 10, 10001)
    y = 2.0 + 3.0 * (1 - np.exp(-t / tau))
    info = step_info(t, y, initial=2.0, target=5.0)
    assert info.rise_time_s == pytest.approx(tau * math.log(9), abs=2e-3)     # 10-90 % of a first-order lag
    assert info.settling_time_s == pytest.approx(-tau * math.log(0.05), abs=2e-3)
    assert info.overshoot_pct == 0.0
    assert info.steady_error_pct < 0.01


def test_second_order_overshoot():
    zeta, wn = 0.4, 2.0
    t = np.linspace(0, 20, 20001)
    wd = wn * math.sqrt(1 - zeta ** 2)
    y = 1 - np.exp(-zeta * wn * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta ** 2) * np.sin(wd * t))
    info = step_info(t, -y, initial=0.0, target=-1.0)            # works for negative steps too
    assert info.overshoot_pct == pytest.approx(100 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta ** 2)), abs=0.05)
    assert info.peak_time_s == pytest.approx(math.pi / wd, abs=2e-3)
    assert info.meets() is True


def test_never_settling_response_is_infinite():
    t = np.linspace(0, 5, 501)
    info = step_info(t, 0.5 * np.ones_like(t), 0.0, 1.0)
    assert math.isinf(info.rise_time_s) and math.isinf(info.settling_time_s)
    assert not info.meets()


def test_a_monotone_response_has_no_peak_time_not_the_end_of_the_record():
    """Table 3 gave 15 s (the record's end) as the peak time of roll and yaw, which never overshoot."""
    t = np.linspace(0, 15, 1501)
    info = step_info(t, 1 - np.exp(-t / 0.3), 0.0, 1.0)
    assert info.overshoot_pct == 0.0 and info.peak_time_s is None
    rising = step_info(t, 1.2 * t / 15, 0.0, 1.0)              # passes the target, still rising at the end
    assert rising.overshoot_pct > 0 and rising.peak_time_s is None
    assert math.isinf(rising.settling_time_s) and rising.as_dict()["settled"] is False


def test_the_settling_band_is_the_one_stated():
    """5 % by default (metrics.SETTLE_PCT, stated in DEFINITIONS), 2 % when asked as MATLAB's default."""
    from gcs_tools.lab.metrics import DEFINITIONS, SETTLE_PCT
    tau = 0.5
    t = np.linspace(0, 10, 10001)
    y = 1 - np.exp(-t / tau)
    assert SETTLE_PCT == 5.0 and f"+-{SETTLE_PCT:g} %" in DEFINITIONS
    assert step_info(t, y, 0.0, 1.0).settling_time_s == pytest.approx(-tau * math.log(0.05), abs=2e-3)
    assert step_info(t, y, 0.0, 1.0, settle_pct=2.0).settling_time_s == pytest.approx(-tau * math.log(0.02), abs=2e-3)


def test_tracking_error_is_actual_minus_reference():
    from gcs_tools.lab.metrics import tracking_error, tracking_stats
    e = tracking_error([[1.0, 0.0, 2.5]], [[0.0, 0.5, 2.0]])
    np.testing.assert_allclose(e, [[1.0, -0.5, 0.5]])
    s = tracking_stats(np.vstack([e, e]))
    assert s["mean_m"] == {"x": 1.0, "y": -0.5, "z": 0.5} and s["max_abs_m"]["y"] == 0.5
