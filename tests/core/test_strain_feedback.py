"""The example controller's law (control/strain_feedback.py) against values worked out by hand:
the first sample closes the loop without a kick, the washout is a backward-Euler low-pass, and
the flap command is -K (eps - eps_bar) clipped at both limits."""
import pytest

from strainbeam_ros.control.strain_feedback import StrainGains, WashoutState, update

G = StrainGains(gain=100.0, washout=2.0, limit=0.2)


def test_first_sample_starts_the_washout_at_the_reading_and_commands_nothing():
    s, delta = update(G, WashoutState(), 0.0, 3e-4)
    assert delta == 0.0 and s.mean == 3e-4 and s.t == 0.0


def test_washout_and_gain_by_hand():
    s, _ = update(G, WashoutState(), 0.0, 0.0)
    s, delta = update(G, s, 0.01, 1e-3)
    # eps_bar = 0 + 0.01 / (2 + 0.01) (1e-3 - 0) = 4.975e-6; delta = -100 (1e-3 - 4.975e-6)
    assert s.mean == pytest.approx(0.01 / 2.01 * 1e-3, rel=1e-12)
    assert delta == pytest.approx(-100.0 * (1e-3 - 0.01 / 2.01 * 1e-3), rel=1e-12)


@pytest.mark.parametrize("eps,expected", [(0.01, -0.2), (-0.01, 0.2), (0.0019, -0.19)])
def test_flap_command_is_clipped_at_both_limits(eps, expected):
    s = WashoutState(t=0.0, mean=0.0)
    _, delta = update(G, s, 0.0, eps)  # dt = 0: the washout holds its mean, delta = -K eps
    assert delta == pytest.approx(expected, rel=1e-12)


def test_limits_of_a_narrower_flap():
    g = StrainGains(gain=50.0, washout=1.0, limit=0.05)
    s = WashoutState(t=1.0, mean=1e-4)
    assert update(g, s, 1.0, 1e-4 + 5e-3)[1] == pytest.approx(-0.05)
    assert update(g, s, 1.0, 1e-4 - 5e-3)[1] == pytest.approx(0.05)
    assert update(g, s, 1.0, 1e-4 + 5e-4)[1] == pytest.approx(-0.025)
