"""PID behaviour: derivative on measurement, D low-pass, integrator clamp, back-calculation, bumpless reset."""
import math

import numpy as np
import pytest

from autopilot.control.pid import PID

DT = 0.02


def test_pid_terms_add_up_and_integrator_accumulates_ki_e_dt():
    pid = PID(kp=2.0, ki=0.5, kd=0.0, imax=10.0)
    for _ in range(50):
        out = pid.update(1.0, 0.0, DT, ff=0.3)
    assert pid.i == pytest.approx(0.5 * 1.0 * DT * 50)
    assert out == pytest.approx(2.0 + pid.i + 0.3)


def test_setpoint_step_kicks_only_the_p_term():
    """Derivative on measurement: a target step changes the output by kp * step, not by kd * step / dt."""
    pid = PID(kp=3.0, ki=0.0, kd=5.0)
    for _ in range(10):
        pid.update_from(0.0, 0.0, DT)
    before = pid.output
    after = pid.update_from(1.0, 0.0, DT)     # target jumps by 1, measurement still
    assert after - before == pytest.approx(3.0)
    assert pid.d == 0.0
    moved = pid.update_from(1.0, 0.1, DT)    # now the measurement moves: D opposes it
    assert pid.d == pytest.approx(-5.0 * 0.1 / DT)
    assert moved < after


def test_derivative_low_pass_matches_first_order_filter():
    fc = 2.0
    pid = PID(kd=1.0, d_filter_hz=fc)
    ys = [-pid.update(0.0, 1.0, DT) for _ in range(200)]     # a unit step in the measured rate
    alpha = DT / (DT + 1.0 / (2 * math.pi * fc))
    expected = 1.0 - (1.0 - alpha) ** np.arange(1, 201)
    assert np.allclose(ys, expected)
    assert ys[0] < 0.3                                        # filtered, not the raw step
    # and it attenuates a fast alternating rate (noise) far more than the unfiltered one
    noisy = PID(kd=1.0, d_filter_hz=fc)
    outs = [noisy.update(0.0, (-1.0) ** k, DT) for k in range(400)]
    assert max(abs(o) for o in outs[200:]) < 0.15          # alpha / (2 - alpha) = 0.11 of the raw 1.0


def test_integrator_is_clamped_to_imax():
    pid = PID(kp=0.0, ki=10.0, imax=0.7)
    for _ in range(500):
        pid.update(1.0, 0.0, DT)
    assert pid.i == pytest.approx(0.7)
    for _ in range(500):
        pid.update(-1.0, 0.0, DT)
    assert pid.i == pytest.approx(-0.7)


def test_back_calculation_bleeds_the_integrator_when_output_is_not_delivered():
    """With the actuator saturated (nothing beyond 1.0 delivered) the integrator stops far short of
    IMAX, so the loop recovers at once when the error reverses: less windup than clamping alone."""
    def run(tell):
        pid = PID(kp=1.0, ki=2.0, imax=50.0)
        for _ in range(300):
            out = pid.update(2.0, 0.0, DT)
            if tell:
                pid.saturated(min(1.0, 1.0 / out))     # actuator saturates at 1.0
        return pid
    clamped_only, back_calc = run(False), run(True)
    assert clamped_only.i > 10.0
    # equilibrium of dI/dt = ki e + (1 - output) / Tt, Tt = kp / ki (Astrom & Hagglund eq. 3.11), in the
    # discrete order (integrate, then bleed): I = ki e Tt - kp e + 1 - ki e dt = 1 - 0.08
    assert back_calc.i == pytest.approx(1.0 - 2.0 * 2.0 * DT, abs=1e-4)

    def steps_to_reverse(pid):
        steps = 0
        while pid.update(-0.5, 0.0, DT) > 0.0:
            steps += 1
        return steps
    assert steps_to_reverse(back_calc) * 10 < steps_to_reverse(clamped_only)


def test_output_limit_clamps_and_back_calculates():
    pid = PID(kp=1.0, ki=1.0, imax=100.0, output_max=1.5)
    for _ in range(1000):
        out = pid.update(5.0, 0.0, DT)
    assert out == 1.5
    assert pid.i < 1.5     # integrator held back near the limit instead of running to 100


def test_bumpless_reset_keeps_the_output():
    pid = PID(kp=2.0, ki=1.0, kd=0.5, imax=10.0)
    pid.reset(output=3.0, error=0.4, rate=0.2, ff=0.1)
    out = pid.update(0.4, 0.2, DT, ff=0.1)
    assert out == pytest.approx(3.0 + 1.0 * 0.4 * DT)     # only the one step of integration differs
    pid.reset(output=-2.0, measurement=5.0)
    out = pid.update_from(5.0, 5.0, DT)                    # no D kick from the differencing either
    assert out == pytest.approx(-2.0)


def test_bad_input_raises_and_changes_nothing():
    pid = PID(kp=1.0, ki=1.0, imax=1.0)
    pid.update(1.0, 0.0, DT)
    state = (pid.i, pid.output)
    with pytest.raises(ValueError):
        pid.update(1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        pid.set_gains(-1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        pid.reset(output=math.nan)
    assert (pid.i, pid.output) == state and pid.kp == 1.0


def test_a_pid_on_external_rows_keeps_its_gains_and_state_there():
    """The controller keeps its six loops in arrays and hands out PIDs that are views on them."""
    from autopilot.control.pid import G_KP, N_GAINS, N_STATE, S_INTEG, S_OUTPUT
    gains, state = np.zeros((2, N_GAINS)), np.zeros((2, N_STATE))
    pid = PID(kp=2.0, ki=1.0, imax=5.0, gains=gains[1], state=state[1])
    out = pid.update(0.5, 0.0, DT)
    assert gains[1, G_KP] == 2.0 and state[1, S_OUTPUT] == out and state[1, S_INTEG] == pid.i > 0.0
    assert not gains[0].any() and not state[0].any()          # the neighbouring row is untouched
    with pytest.raises(ValueError):
        PID(gains=np.zeros(3))
