import numpy as np
import pytest

from vs_paper import stiffness as S
from vs_paper.go2 import JOINT_NAMES


def act(mode, stiff):
    return np.concatenate([np.zeros(12, np.float32), np.asarray(stiff, np.float32)])


def test_mode_dims_match_the_paper():
    # 12 joint targets + stiffness components: 0, 0, 3 joint types, 4 legs, 12 joints, 4 legs + 3 types
    paper = {"P20": 12, "P50": 12, "PJS": 15, "PLS": 16, "IJS": 24, "HJLS": 19}
    for name, size in paper.items():
        assert S.MODES[name] == size
        assert S.get_mode(name).action_size == size


def test_fixed_modes():
    kp, kd = S.stiffness_from_action("P20", np.zeros(12))
    np.testing.assert_allclose(kp, 20.0)
    np.testing.assert_allclose(kd, 1.0)
    kp, _ = S.stiffness_from_action("P50", np.ones((3, 12)))
    assert kp.shape == (3, 12) and np.allclose(kp, 50.0)


def test_pjs_groups_by_joint_type():
    kp, kd = S.stiffness_from_action("PJS", act("PJS", [1.0, 0.0, -1.0]))
    np.testing.assert_allclose(kp, np.tile([60.0, 40.0, 20.0], 4), rtol=1e-6)
    np.testing.assert_allclose(kd, 0.2 * np.sqrt(kp), rtol=1e-6)


def test_pls_groups_by_leg():
    kp, _ = S.stiffness_from_action("PLS", act("PLS", [1.0, 0.5, 0.0, -1.0]))
    np.testing.assert_allclose(kp, np.repeat([60.0, 50.0, 40.0, 20.0], 3), rtol=1e-6)


def test_ijs_is_per_joint():
    s = np.linspace(-1, 1, 12)
    kp, _ = S.stiffness_from_action("IJS", act("IJS", s))
    np.testing.assert_allclose(kp, 40.0 * (1 + 0.5 * s), rtol=1e-6)


def test_hjls_outer_product_post_fix_formula():
    legs = np.array([1.0, -1.0, 0.0, 0.5])
    grp = np.array([1.0, 0.0, -1.0])
    kp, _ = S.stiffness_from_action("HJLS", act("HJLS", np.concatenate([legs, grp])))
    leg, g = 0.5 * legs + 0.5, 0.5 * grp + 0.5
    expected = np.array([40.0 * (0.5 + leg[j // 3] * g[j % 3]) for j in range(12)])
    np.testing.assert_allclose(kp, expected, rtol=1e-6)
    assert kp[0] == pytest.approx(60.0) and kp[3] == pytest.approx(20.0)


def test_variable_kp_clipped_to_range_and_raw_kept():
    a = act("PLS", [-3.0, 3.0, 0.0, 0.0])  # unclipped Gaussian samples can go past ±1
    kp, kd = S.stiffness_from_action("PLS", a)
    assert np.all(np.asarray(kp) >= 20.0) and np.all(np.asarray(kp) <= 60.0)
    assert np.all(np.isfinite(kd))
    assert np.asarray(S.raw_kp("PLS", a))[0] == pytest.approx(40.0 * (1 - 1.5))


def test_errors_name_valid_choices():
    with pytest.raises(ValueError, match="valid modes.*PLS"):
        S.get_mode("PLX")
    with pytest.raises(ValueError, match="size 16"):
        S.stiffness_from_action("PLS", np.zeros(15))


def test_custom_grouping_and_coverage_check():
    front = [j for j in JOINT_NAMES if j[1] == "F" or j.startswith("F")]
    rear = [j for j in JOINT_NAMES if j.startswith("R")]
    m = S.grouped("FRONT_REAR", {"front": front, "rear": rear})
    assert m.action_size == 14
    kp, _ = S.stiffness_from_action(m, act(m, [1.0, -1.0]))
    np.testing.assert_allclose(kp, [60.0] * 6 + [20.0] * 6, rtol=1e-6)
    with pytest.raises(ValueError, match="missing \\['RR_hip'"):
        S.grouped("BAD", {"front": front, "rear": rear[1:]})
    with pytest.raises(ValueError, match="repeated"):
        S.grouped("BAD", {"a": front, "b": rear + ["FR_hip"]})
    with pytest.raises(ValueError, match="unknown joint"):
        S.grouped("BAD", {"a": ["FR_knee"]})


@pytest.mark.parametrize("name", ["P20", "P50", "PJS", "PLS", "IJS", "HJLS"])
def test_mode_as_arrays_matches_mode_functions(name):
    """The array form (one program, several modes) gives the same gains, also padded to 24 actions."""
    m = S.get_mode(name)
    rng = np.random.default_rng(3)
    for size in (m.action_size, 24):
        mp = S.mode_params(m, size)
        for _ in range(5):
            a = rng.normal(0, 1.5, m.action_size).astype(np.float32)  # past ±1 too: clipping path
            padded = np.concatenate([a, rng.normal(0, 1, size - m.action_size).astype(np.float32)])
            np.testing.assert_allclose(S.raw_kp_params(mp, padded), S.raw_kp(m, a), rtol=1e-6, atol=1e-5)
            kp, kd = S.stiffness_from_params(mp, padded)
            ekp, ekd = S.stiffness_from_action(m, a)
            np.testing.assert_allclose(kp, ekp, rtol=1e-6, atol=1e-5)
            np.testing.assert_allclose(kd, ekd, rtol=1e-6, atol=1e-6)
        assert float(np.sum(np.asarray(mp.act_mask))) == m.action_size
    with pytest.raises(ValueError, match="size >= 24"):
        S.mode_params("IJS", 16)


@pytest.mark.parametrize("mode", ["P20", "P50"])
def test_fixed_modes_pay_no_kp_limit_at_either_scale(mode):
    """P20/P50 set no stiffness: their raw Kp is the fixed Kp, inside their (point) range, so the limit
    penalty's Kp part is 0 at the authors' scale and at ours, whatever the (padded) action holds."""

    mp = S.mode_params(mode, 24)
    a = 3.0 * np.random.default_rng(0).normal(size=(64, 24)).astype(np.float32)
    raw = np.asarray(S.raw_kp_params(mp, a))
    assert np.all(raw == float(mp.fixed_kp))
    lo, hi = np.asarray(mp.kp_range)
    excess = np.maximum(lo - raw, 0) + np.maximum(raw - hi, 0)
    assert np.all(excess == 0.0)  # so the Kp part is 0 at any scale (1 or 1/p_gain)


def test_unclipped_gains_keep_kd_finite():
    """clip=False: Kp follows the action below 20 and above 60; Kp <= 0 gets Kd 0 instead of NaN."""
    a = act("PLS", [-1.6, -2.5, 1.5, 3.0])
    kp, kd = (np.asarray(x) for x in S.stiffness_from_action("PLS", a, saturate=False))
    np.testing.assert_allclose(kp[::3], [8.0, -10.0, 70.0, 100.0], rtol=1e-6)
    np.testing.assert_allclose(kd[::3], [0.2 * np.sqrt(8.0), 0.0, 0.2 * np.sqrt(70.0), 2.0], rtol=1e-6)
    kp_c, _ = S.stiffness_from_action("PLS", a)
    np.testing.assert_allclose(np.asarray(kp_c)[::3], [20.0, 20.0, 60.0, 60.0])
