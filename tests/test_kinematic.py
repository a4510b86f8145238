"""Reference angles, errors (4) and the kinematic law (7)."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from auvctl.kinematic import kinematic_law, reference_angles, tracking_errors
from auvctl.signals import wrap_angle
from auvplant.trajectories import helix_46, spiral_44
from auvmodel.vehicle import kinematics

GAINS = dict(k_x=0.6, k_y=0.5, k_z=0.45, k_theta=5.0, k_psi=3.0, o=1.0)


def test_reference_angles_hand_values():
    # P_r' = (2, 0, 1): v_p = sqrt(5), theta_r = -atan(1/2), psi_r = 0
    v_p, th, ps, _, _ = reference_angles(2.0, 0.0, 1.0, 0.0, 0.0, 0.0)
    assert v_p == pytest.approx(math.sqrt(5.0), abs=1e-15)
    assert th == pytest.approx(-math.atan(0.5), abs=1e-15)
    assert ps == 0.0
    # heading north-west, climbing (z' < 0 means up): theta_r > 0
    _, th, ps, _, _ = reference_angles(-1.0, 1.0, -math.sqrt(2.0), 0.0, 0.0, 0.0)
    assert th == pytest.approx(math.pi / 4, abs=1e-15)
    assert ps == pytest.approx(3 * math.pi / 4, abs=1e-15)


@pytest.mark.parametrize("traj", [spiral_44, helix_46])
@pytest.mark.parametrize("t", [0.0, 13.7, 71.2, 140.0])
def test_reference_rates_match_numerical_derivative(traj, t):
    def angles(tt):
        r = traj(tt)
        return reference_angles(*r[3:9])[1:3]
    dt = 1e-5
    (th_p, ps_p), (th_m, ps_m) = angles(t + dt), angles(t - dt)
    _, _, _, dth, dps = reference_angles(*traj(t)[3:9])
    assert dth == pytest.approx((th_p - th_m) / (2 * dt), abs=1e-8)
    assert dps == pytest.approx(wrap_angle(ps_p - ps_m) / (2 * dt), abs=1e-8)


def test_vertical_reference_is_finite():
    v_p, th, ps, dth, dps = reference_angles(0.0, 0.0, 1.0, 0.1, 0.0, 0.0)
    assert (v_p, th, ps, dth, dps) == (1.0, -math.pi / 2, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("theta,psi", [(0.0, 0.0), (0.3, -2.0), (-0.7, 3.1), (1.2, 0.9)])
def test_R1_is_earth_to_body_rotation(theta, psi):
    d = np.array([1.5, -2.0, 0.7])
    x_e, y_e, z_e, _, _ = tracking_errors(*d, theta, psi, 0.0, 0.0, 0.0, 0.0, 0.0)
    R_body_to_earth = Rotation.from_euler("ZY", [psi, theta]).as_matrix()
    np.testing.assert_allclose([x_e, y_e, z_e], R_body_to_earth.T @ d, atol=1e-14)
    # consistent with the kinematics (2): R1 maps J(eta) nu back to (u, v, w)
    rates = kinematics(theta, psi, 0.4, -0.2, 0.1, 0.0, 0.0)[:3]
    back = tracking_errors(*rates, theta, psi, 0.0, 0.0, 0.0, 0.0, 0.0)[:3]
    np.testing.assert_allclose(back, [0.4, -0.2, 0.1], atol=1e-15)


def test_errors_at_known_pose():
    # psi = pi/2, theta = 0: body x points along earth y
    e = tracking_errors(1.0, 2.0, 3.0, 0.0, math.pi / 2, 0.0, 0.0, 0.0, 0.1, 3.0)
    np.testing.assert_allclose(e[:3], [2.0, -1.0, 3.0], atol=1e-15)
    assert e[3] == pytest.approx(-0.1)
    assert e[4] == pytest.approx(math.pi / 2 - 3.0)


@pytest.mark.parametrize("a,expected", [(3.0, 3.0), (math.pi, math.pi), (-math.pi, math.pi),
                                        (6.0, 6.0 - 2 * math.pi), (-7.0, -7.0 + 2 * math.pi)])
def test_wrap_angle(a, expected):
    assert wrap_angle(a) == pytest.approx(expected, abs=1e-15)


@pytest.mark.parametrize("case,expected", [
    # theta = theta_r = psi_e = theta_e = 0, x_e = 1, y_e = 2, z_e = -1, v_p = 2:
    # u_d = -0.6 + 2 - 0.5*2*1/(1+1) = 0.9; q_d = 0.05 + 2*(-1) = -1.95 (sign(sin 0) = 0);
    # r_d = 0.02 - 2*2 = -3.98
    (dict(x_e=1.0, y_e=2.0, z_e=-1.0, theta_e=0.0, psi_e=0.0, theta=0.0, v_p=2.0, theta_r=0.0,
          theta_r_dot=0.05, psi_r_term=0.02), (0.9, -1.95, -3.98)),
    # theta_e = pi/2 (sin = 1), psi_e = pi/2 (cos = 0, sin = 1), x_e = -3, z_e = 2, y_e = 0:
    # u_d = 1.8 + 0 + 0 - 0 = 1.8; q_d = -5 + 0 + 0 - 0.45*2*1/(1+1) = -5.45; r_d = -3
    (dict(x_e=-3.0, y_e=0.0, z_e=2.0, theta_e=math.pi / 2, psi_e=math.pi / 2, theta=0.0, v_p=1.0,
          theta_r=0.0, theta_r_dot=0.0, psi_r_term=0.0), (1.8, -5.45, -3.0)),
    # theta = theta_r = pi/3, others 0, v_p = 2: u_d = 2 (sin^2 + cos^2) = 2; q_d = 0; r_d = 0
    (dict(x_e=0.0, y_e=0.0, z_e=0.0, theta_e=0.0, psi_e=0.0, theta=math.pi / 3, v_p=2.0,
          theta_r=math.pi / 3, theta_r_dot=0.0, psi_r_term=0.0), (2.0, 0.0, 0.0)),
])
def test_kinematic_law_hand_values(case, expected):
    got = kinematic_law(**GAINS, **case)
    np.testing.assert_allclose(got, expected, atol=1e-14)


@pytest.mark.parametrize("seed", range(6))
def test_lyapunov_derivative_matches_eq8(seed):
    """With the vehicle moving at (u_d, q_d, r_d) of (7) and arbitrary (v, w),
    the derivative of V_kin (5) along the true error dynamics equals (8)."""
    rng = np.random.default_rng(seed)
    traj = [spiral_44, helix_46][seed % 2]
    t0 = rng.uniform(0, 150)
    ref0 = traj(t0)
    pose = np.array(ref0[:3]) + rng.uniform(-3, 3, 3)
    theta, psi = rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)
    v, w = rng.uniform(-0.3, 0.3, 2)

    def errors(P, th, ps, tt):
        r = traj(tt)
        _, th_r, ps_r, _, _ = reference_angles(*r[3:9])
        return tracking_errors(*P, th, ps, *r[:3], th_r, ps_r)

    x_e, y_e, z_e, th_e, ps_e = errors(pose, theta, psi, t0)
    v_p, th_r, _, dth_r, dps_r = reference_angles(*ref0[3:9])
    u_d, q_d, r_d = kinematic_law(**GAINS, x_e=x_e, y_e=y_e, z_e=z_e, theta_e=th_e, psi_e=ps_e,
                                  theta=theta, v_p=v_p, theta_r=th_r, theta_r_dot=dth_r,
                                  psi_r_term=dps_r)
    rates = np.array(kinematics(theta, psi, u_d, v, w, q_d, r_d))

    def V(dt):
        P = pose + dt * rates[:3]
        xe, ye, ze, the, pse = errors(P, theta + dt * rates[3], psi + dt * rates[4], t0 + dt)
        return 0.5 * (xe ** 2 + ye ** 2 + ze ** 2) + (1 - math.cos(pse)) + (1 - math.cos(the))

    dt = 1e-5
    Vdot = (V(dt) - V(-dt)) / (2 * dt)
    g = GAINS
    eq8 = (-g["k_x"] * x_e ** 2 - g["k_psi"] * math.sin(ps_e) ** 2 - g["k_theta"] * math.sin(th_e) ** 2
           + v * y_e - g["k_y"] * abs(y_e) * abs(x_e) / (g["o"] + abs(x_e))
           - g["k_z"] * abs(z_e) * abs(math.sin(th_e)) / (g["o"] + abs(math.sin(th_e)))
           + z_e * (w + v_p * math.sin(th_r) * math.cos(theta) * (1 - math.cos(ps_e))))
    assert Vdot == pytest.approx(eq8, abs=1e-6 * max(1.0, abs(eq8)))
