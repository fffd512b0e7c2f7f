"""Sampling designs: Sobol', Latin hypercube and grid over the actuator box (the strokes or a
box per actuator) and over a trajectory's parameter, checked by their defining properties,
and the study keys that ask for them."""

import itertools

import numpy as np
import pytest

from placement.campaign.study.designs import (
    ActuatorBox,
    box_settings,
    chain,
    snake,
    trajectory_points,
    unit_design,
)
from placement.campaign.study.reader import load_study
from placement.errors import StudyError

from repo import MODELS


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def vgt_study(tmp_path, configurations, head=""):
    return write(tmp_path, f'{head}model = "{(MODELS / "vgt4.toml").as_posix()}"\n'
                           f'reduced = "{(MODELS / "vgt4_reduced.toml").as_posix()}"\n'
                           f'[configurations]\n{configurations}')


def strata(z: np.ndarray) -> np.ndarray:
    """The stratum (of len(z) equal ones) of every coordinate of unit points z (n, d)."""
    return np.floor(z * len(z)).astype(int)


@pytest.mark.parametrize("kind", ["sobol", "lhs"])
def test_every_coordinate_has_one_point_in_each_of_n_strata(kind):
    for n, d, seed in ((16, 4, 1), (64, 2, 7), (8, 5, 3)):
        z = unit_design(kind, n, d, seed)
        assert z.shape == (n, d) and z.min() >= 0 and z.max() < 1
        for k in range(d):           # a (0, m, 1)-net / a Latin hypercube: a permutation
            assert sorted(strata(z)[:, k]) == list(range(n))
    np.testing.assert_array_equal(unit_design(kind, 16, 3, 5), unit_design(kind, 16, 3, 5))
    assert not np.array_equal(unit_design(kind, 16, 3, 5), unit_design(kind, 16, 3, 6))


def test_sobol_points_are_balanced_in_two_dimensions_too():
    """A scrambled Sobol' net of 2^m points: every box of size 1/2^a × 1/2^b with a + b = m
    holds exactly one point (t = 0 for the first two coordinates)."""
    z = unit_design("sobol", 64, 2, 11)
    for a in range(7):
        b = 6 - a
        cells = np.floor(z[:, 0] * 2 ** a).astype(int) * 2 ** b + np.floor(z[:, 1] * 2 ** b)
        assert len(set(cells)) == 64


def test_a_grid_design_is_the_product_of_equal_levels_one_step_at_a_time():
    z = unit_design("grid", 3, 2, None)
    assert {tuple(p) for p in z} == {(a, b) for a in (0, 0.5, 1) for b in (0, 0.5, 1)}
    steps = np.abs(np.diff(z, axis=0))
    assert np.all((steps > 0).sum(axis=1) == 1) and np.allclose(steps.max(axis=1), 0.5)
    assert unit_design("grid", 1, 3, None).tolist() == [[0.5, 0.5, 0.5]]
    assert snake([[1, 2], [3, 4]]) == [(1, 3), (1, 4), (2, 4), (2, 3)]


def test_a_chain_visits_the_nearest_point_left_each_time():
    rng = np.random.default_rng(0)
    points = rng.random((40, 3))
    order = chain(points, np.zeros(3))
    assert sorted(order) == list(range(40))
    here, left = np.zeros(3), set(range(40))
    for k in order:                                    # brute force
        nearest = min(left, key=lambda j: (np.sum((points[j] - here) ** 2), j))
        assert k == nearest
        left.remove(k)
        here = points[k]


def test_box_settings_lie_in_the_box_and_hold_the_fixed_actuators():
    box = ActuatorBox.from_ranges({"a1": (2.0, 3.0), "a2": (2.7, 2.7), "a3": (1.9, 2.9)})
    assert box.actuators == ("a1", "a3") and box.fixed == {"a2": 2.7}
    settings = box_settings(box, "lhs", 10, 4, np.array([2.5, 2.4]))
    lengths = np.array([[s["a1"], s["a3"]] for s in settings])
    assert all(s["a2"] == 2.7 for s in settings)
    assert np.all((lengths >= box.lower) & (lengths <= box.upper))
    z = box.unit(lengths)
    assert sorted(strata(z)[:, 0]) == list(range(10))
    start = np.argmin(np.sum((z - box.unit([2.5, 2.4])) ** 2, axis=1))
    np.testing.assert_array_equal(lengths[0], lengths[start])    # the chain's first point


def test_trajectory_points_lie_on_the_polyline_in_order_of_its_parameter():
    corners = np.array([[0.0, 0.0], [3.0, 0.0], [3.0, 1.0]])   # lengths 3 and 1
    for kind in ("grid", "sobol", "lhs"):
        p = trajectory_points(corners, kind, 8, 2)
        on_first = np.isclose(p[:, 1], 0.0) & (p[:, 0] <= 3.0)
        on_second = np.isclose(p[:, 0], 3.0) & (p[:, 1] <= 1.0)
        assert np.all(on_first | on_second)
        t = np.where(on_first, p[:, 0], 3.0 + p[:, 1]) / 4.0        # the arc-length parameter
        assert np.all(np.diff(t) >= 0)
        if kind != "grid":
            assert sorted(np.floor(t * 8).astype(int)) == list(range(8))
    np.testing.assert_allclose(trajectory_points(corners, "grid", 5, None)[:, 0],
                               [0.0, 1.0, 2.0, 3.0, 3.0])


def test_a_study_samples_the_strokes_or_the_box_given(tmp_path):
    s = load_study(vgt_study(tmp_path, 'sampling = "sobol"\nn = 32\nseed = 5\n'))
    reduced = s.reduced
    spec = s.configurations
    assert spec.kind == "sampling" and spec.design == "sobol" and spec.seed == 5
    assert len(spec.settings) == 32 and spec.box.actuators == ("a1", "a2", "a3", "a4")
    lo = reduced.min_length[reduced.rod_indices(spec.box.actuators)]
    hi = reduced.max_length[reduced.rod_indices(spec.box.actuators)]
    z = (np.array([[t[a] for a in spec.box.actuators] for t in spec.settings]) - lo) / (hi - lo)
    np.testing.assert_allclose(np.sort(z, axis=0), np.sort(unit_design("sobol", 32, 4, 5), axis=0))
    boxed = load_study(vgt_study(tmp_path, 'sampling = "lhs"\nn = 5\n'
                                           'box = { a1 = [2.2, 2.4], a3 = [2.5, 2.5] }\n',
                                 head="seed = 9\n")).configurations
    assert boxed.seed == 9 and boxed.box.fixed == {"a3": 2.5}
    assert all(2.2 <= t["a1"] <= 2.4 and t["a3"] == 2.5 for t in boxed.settings)
    corners = load_study(vgt_study(tmp_path, 'sampling = "grid"\nn = 2\n')).configurations
    assert len(corners.settings) == 16
    assert {tuple(t[a] for a in corners.box.actuators) for t in corners.settings} == set(
        itertools.product(*zip(corners.box.lower, corners.box.upper)))


def test_a_study_samples_a_trajectory(tmp_path):
    text = (f'model = "{(MODELS / "fig7.toml").as_posix()}"\n[configurations.trajectory]\n'
            'node = "P"\nfile = "{}"\nsampling = "lhs"\nn = 6\nseed = 2\n'
            .replace("{}", (MODELS / "fig7_trajectory.csv").as_posix()))
    spec = load_study(write(tmp_path, text)).configurations
    assert spec.kind == "trajectory" and spec.design == "lhs" and len(spec.targets) == 6


@pytest.mark.parametrize("configurations, expected", [
    ('sampling = "sobol"\nn = 50\n', "configurations.n: a Sobol' design needs a power of 2"),
    ('sampling = "halton"\nn = 8\n', 'configurations.sampling: expected one of grid, sobol, '
                                     'lhs, got "halton"'),
    ('sampling = "lhs"\n', "configurations: give n, the size of the lhs design"),
    ('grid = { a1 = [2.2] }\nn = 4\n', "configurations.n: only with sampling (here: grid)"),
    ('sampling = "lhs"\nn = 4\nbox = { a1 = [2.4, 2.2] }\n',
     "configurations.box.a1: [lo, hi] with hi < lo"),
    ('sampling = "lhs"\nn = 4\nbox = { a1 = [1.0, 2.2] }\n',
     'configurations.box.a1[0]: length 1 is outside the stroke'),
    ('sampling = "lhs"\nn = 4\nbox = { c1_LR = [1.0, 2.2] }\n',
     'configurations.box.c1_LR: rod "c1_LR"'),
    ('sampling = "lhs"\nn = 4\nunreachable = "ignore"\n',
     'configurations.unreachable: expected one of error, skip, got "ignore"'),
])
def test_bad_sampling_keys_are_refused_with_their_key_path(tmp_path, configurations, expected):
    with pytest.raises(StudyError) as info:
        load_study(vgt_study(tmp_path, configurations))
    assert expected in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("head, configurations, expected", [
    ('aggregate = "mean"\nrefine = {}\n', 'grid = { a1 = [2.2, 2.4] }\n',
     'refine: refinement looks for the worst configuration: it needs aggregate = "max"'),
    ('refine = {}\n', 'sequence = [{ a1 = 2.2 }]\n', "refine: refinement searches the "
                                                     "actuator box"),
    ('refine = { rounds = 0 }\n', 'grid = { a1 = [2.2, 2.4] }\n',
     "refine.rounds: expected an integer >= 1, got 0"),
    ('refine = { start = 2 }\n', 'grid = { a1 = [2.2, 2.4] }\n',
     "refine: unknown option 'start'"),
])
def test_bad_refine_keys_are_refused(tmp_path, head, configurations, expected):
    with pytest.raises(StudyError) as info:
        load_study(vgt_study(tmp_path, configurations, head=head))
    assert expected in str(info.value) and "\n" not in str(info.value)


def test_a_campaign_on_a_sampled_trajectory_solves_targets_on_its_polyline(tmp_path):
    import pandas as pd

    from placement.campaign.runner import run_campaign
    corners = [[2.75, 2.1], [2.6, 2.25], [2.45, 2.3]]
    text = (f'model = "{(MODELS / "fig7.toml").as_posix()}"\nmethods = ["greedy"]\n'
            f'[configurations.trajectory]\nnode = "P"\npoints = {corners}\n'
            f'sampling = "lhs"\nn = 5\nseed = 3\n')
    run_campaign(write(tmp_path, text), output=tmp_path / "out", quiet=True)
    table = pd.read_csv(tmp_path / "out" / "configurations.csv")
    assert list(table["source"]) == ["inverse"] * 5 and (table["status"] == "ok").all()
    targets = table[["target_P_x_m", "target_P_y_m"]].to_numpy()
    np.testing.assert_allclose(targets, trajectory_points(corners, "lhs", 5, 3), atol=1e-12)
