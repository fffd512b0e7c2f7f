"""Placement with force and stroke limits, the residual measure and requirements.

The batched objective with limits is checked against the direct formulas with limits
(``vgtcore.correction.direct.correct``, scenario by scenario); its worst-case shortcut against its
own exact per-scenario values; exhaustive search against a brute-force loop over the direct
formulas and, where a limit binds everywhere, against the closed form of that regime; bnb
against exhaustive; the requirement against an enumeration.
"""

import itertools
import json

import numpy as np
import pytest

from placement.search import Problem, build_scenarios, search
from placement.search.requirement import smallest_u
from vgtcli import main
from vgtcore import Statics, load_model, model_from_dict, model_to_dict
from vgtcore.correction.direct import correct
from vgtcore.correction.limits import Limits
from vgtexamples.models import warren

WARREN8 = "studies/models/warren8.toml"


def twin_truss():
    data = model_to_dict(warren(bays=4, components=True))
    data["rods"].append(dict(next(r for r in data["rods"] if r["id"] == "D1"), id="D1twin"))
    return model_from_dict(data, source="twin")


def configurations(model, n=3, seed=0):
    """The model and n − 1 copies with its nodes moved by up to 5 mm (other k = EA/l)."""
    rng = np.random.default_rng(seed)
    return {f"m{i}": model.coords + (0 if i == 0 else rng.uniform(-5e-3, 5e-3, model.coords.shape))
            for i in range(n)}


def limits_of(model, seed=1):
    """Force limits on some rods, stroke limits on others, both on the rest."""
    rng = np.random.default_rng(seed)
    rods = {}
    for rid in model.rod_ids:
        kind = rng.integers(0, 3)
        F, e = rng.uniform(2e3, 4e4), rng.uniform(2e-5, 2e-4)
        rods[rid] = ({"max_force": F} if kind == 0 else {"max_stroke": e} if kind == 1
                     else {"max_force": F, "max_stroke": e})
    return Limits.of(model, rods=rods)


@pytest.mark.parametrize("objective", ["energy", "points", "component"])
def test_batched_objective_with_limits_equals_the_direct_formulas(objective):
    model = twin_truss()
    limits = limits_of(model)
    coords = configurations(model)
    sc = build_scenarios(model, coords, objective=objective, n_jobs=1, limits=limits)
    assert sc.bounds.shape == (3, model.n_rods)
    rng = np.random.default_rng(2)
    X = [np.sort(rng.choice(model.n_rods, size=u, replace=False)) for u in (1, 2, 3, 4, 5)
         for _ in range(4)]
    X.append(np.sort(model.rod_indices(["D1", "D1twin", "T2"])))          # dependent links
    problem = Problem(sc, 3, measure="residual")
    bound_binds = 0
    for S in X:
        ev = problem.objective().evaluate(S[None, :], per_scenario=True)
        for m, name in enumerate(sc.configurations):
            statics = Statics(model.with_coords(coords[name]))
            for l, case in enumerate(sc.loads):
                links = [sc.candidates[i] for i in S]
                ref = correct(statics, case, links, objective, limits=limits)
                np.testing.assert_allclose(sc.bounds[m, S], ref.bounds, rtol=1e-15)
                assert ev.beta[0, m, l] == pytest.approx(ref.beta, rel=1e-9, abs=1e-12)
                residual = (np.sqrt(2 * ref.energy_after) if objective == "points"
                            else ref.energy_after)
                assert ev.measured[0, m, l] == pytest.approx(residual, rel=1e-8,
                                                             abs=1e-12 * ref.energy_before)
                bound_binds += any(a is not None for a in ref.active_bounds)
    assert bound_binds > 10                                    # the limits are not idle


def test_the_worst_case_shortcut_gives_the_exact_worst_scenario():
    model = twin_truss()
    sc = build_scenarios(model, configurations(model, 4), objective="energy", n_jobs=1,
                         limits=limits_of(model, seed=5))
    rng = np.random.default_rng(3)
    for measure in ("ratio", "residual"):
        for u in (2, 4, 6):
            X = np.sort(np.argsort(rng.random((300, model.n_rods)), axis=1)[:, :u], axis=1)
            objective = Problem(sc, u, measure=measure).objective()
            fast = objective.evaluate(X)
            exact = objective.evaluate(X, per_scenario=True)
            flat = exact.measured.reshape(len(X), -1)
            np.testing.assert_array_equal(fast.values, flat.max(axis=1))
            np.testing.assert_array_equal(fast.worst, flat.argmax(axis=1))
            assert objective.bounded_items > 0


def test_a_measure_is_one_object_named_as_files_name_it():
    """Its name in, the measure out; its unit and its value from β and 2V under each
    objective kind (½ 2V β, √(2V β) for the points; a β below 0 by round-off is 0)."""
    from placement.errors import PlacementError
    from placement.search.objective.measures import MEASURES, RATIO, RESIDUAL, measure_of, unit
    from vgtcore.correction.kinds import ENERGY, POINTS

    assert list(MEASURES) == ["ratio", "residual"]
    assert measure_of("ratio") is RATIO and measure_of(RESIDUAL) is RESIDUAL
    with pytest.raises(PlacementError, match=r"^unknown measure 'worst' \(use ratio, residual\)$"):
        measure_of("worst")
    beta, twoV = np.array([[0.25, -1e-17]]), np.array([[8.0, 3.0]])
    assert RATIO.of(beta, twoV, POINTS) is beta
    assert RESIDUAL.of(beta, twoV, POINTS).tolist() == [[np.sqrt(2.0), 0.0]]
    assert RESIDUAL.of(beta, twoV, ENERGY).tolist() == [[1.0, 0.0]]
    assert [unit(kind, m) for kind in ("energy", "points") for m in MEASURES] == ["", "J", "", "m"]


def test_infinite_bounds_give_the_unbounded_values():
    model = twin_truss()
    free = build_scenarios(model, configurations(model), n_jobs=1)
    loose = build_scenarios(model, configurations(model), n_jobs=1,
                            limits=Limits.of(model, max_force=1e30))
    assert free.bounds is None and loose.bounds is not None
    X = np.sort(np.argsort(np.random.default_rng(4).random((200, model.n_rods)), axis=1)[:, :4],
                axis=1)
    a = Problem(free, 4).objective().beta(X)
    b = Problem(loose, 4).objective().beta(X)
    np.testing.assert_array_equal(a, b)                      # no item reaches its bound


def brute_force(model, u, limits, objective="points", case="F1+F2"):
    """min over every set of u candidates of the direct formulas' β with limits."""
    statics = Statics(model)
    rods = [model.rod_ids[i] for i in model.rods_of_kind("rod")]
    best = min((correct(statics, case, links, objective, limits=limits).beta, links)
               for links in itertools.combinations(rods, u))
    return best


def test_a_limit_that_binds_changes_the_optimal_placement_and_the_regime_says_why():
    """Fig. 4's truss, precision points: without limits the best pair is b5 + t5, which
    cancels the points' displacement by two opposed forces of 189 and 544 kN. With 1 kN
    per link every link of any pair saturates, and to first order in the limit b the
    residual is ``V − b Σ_j |g_j|`` (f_j = −b sign g_j): the best set is the u rods with the
    largest |g_j|, the two bottom chords b4, b5 next to the points; no pair can cancel."""
    model = load_model(WARREN8)
    free = build_scenarios(model, objective="points", loads=["F1+F2"], n_jobs=1)
    unbounded = search(Problem(free, 2), "exhaustive", n_jobs=1)
    assert unbounded.links == ("b5", "t5")
    need = np.abs(free.forces(0, unbounded.positions)).max()
    limits = Limits.of(model, max_force=1e3)
    sc = build_scenarios(model, objective="points", loads=["F1+F2"], n_jobs=1, limits=limits)
    for u in (2, 3):
        bounded = search(Problem(sc, u), "exhaustive", n_jobs=1)
        g = np.abs(sc.g[0, 0])
        assert np.sort(g)[::-1][u - 1] > 1.01 * np.sort(g)[::-1][u]   # a strict first order
        top = tuple(sorted(sc.candidates[i] for i in np.argsort(-g)[:u]))
        assert bounded.links == top
        assert np.all(np.abs(sc.forces(0, bounded.positions)) == pytest.approx(1e3, rel=1e-12))
        if u == 2:
            assert bounded.links == ("b4", "b5") != unbounded.links and need > 5e5
            beta, links = brute_force(model, 2, limits)
            assert tuple(sorted(links)) == bounded.links
            assert bounded.objective == pytest.approx(beta, rel=1e-10)


@pytest.mark.parametrize("objective,aggregate,measure", [
    ("energy", "max", "ratio"), ("points", "max", "residual"), ("energy", "mean", "residual"),
    ("component", "max", "ratio")])
def test_every_method_honours_limits_and_bnb_equals_exhaustive(objective, aggregate, measure):
    model = twin_truss()
    sc = build_scenarios(model, configurations(model, 2), objective=objective, n_jobs=1,
                         limits=limits_of(model, seed=7))
    free = build_scenarios(model, configurations(model, 2), objective=objective, n_jobs=1)
    for u in (2, 3):
        problem = Problem(sc, u, aggregate, measure=measure)
        exact = search(problem, "exhaustive", n_jobs=1)
        ideal = search(Problem(free, u, aggregate, measure=measure), "exhaustive", n_jobs=1)
        assert exact.objective > ideal.objective + 1e-6 * abs(exact.objective)   # limits bind
        bnb = search(problem, "bnb", n_jobs=1)
        assert bnb.objective <= exact.objective + 1e-12
        assert bnb.objective == pytest.approx(exact.objective, rel=1e-12, abs=1e-15)
        assert bnb.gap == 0 and exact.gap == 0            # both proven
        # the bound every other result reports (every candidate active, bounded) is valid
        root = search(problem, "greedy", n_jobs=1).lower_bound
        assert 0 < root <= exact.objective + 1e-12
        every = np.arange(sc.n_candidates)[None, :]
        assert root == pytest.approx(problem.objective()(every)[0], rel=1e-12)
        for method, options in (("greedy", {}), ("greedy+swap", {}), ("random", {"samples": 300}),
                                ("ga", {"population": 20, "generations": 15, "starts": 1})):
            r = search(problem, method, seed=0, n_jobs=1, **options)
            ref = problem.objective().value(r.positions)
            unb = Problem(free, u, aggregate, measure=measure).objective().value(r.positions)
            assert r.objective == ref and r.objective >= exact.objective - 1e-12
            assert ref >= unb - 1e-12


def test_the_requirement_picks_the_smallest_u_that_an_enumeration_finds():
    model = load_model(WARREN8)
    limits = Limits.of(model, max_force=5e4)
    sc = build_scenarios(model, objective="points", n_jobs=1, limits=limits)
    best, enumerated = [], []
    for u in (1, 2, 3):
        problem = Problem(sc, u, measure="residual")
        best.append(search(problem, "exhaustive", n_jobs=1))
        X = np.array(list(itertools.combinations(range(sc.n_candidates), u)))
        enumerated.append(problem.objective().per_scenario(X).reshape(len(X), -1).max(axis=1).min())
    assert np.all(np.diff(enumerated) < 0)
    for k, value in enumerate(enumerated):
        between = value * 1.001 if k == 0 else 0.5 * (value + enumerated[k - 1])
        answer = smallest_u(best, between, "m")
        assert answer.result.u == k + 1 and answer.record()["value"] == pytest.approx(value)
    missed = smallest_u(best, 0.5 * enumerated[-1], "m")
    assert missed.result is None and missed.record() is None
    assert "not met up to u = 3" in missed.message and "above the requirement" in missed.message


def test_vgt_search_with_limits_measure_and_requirement(capsys):
    args = [WARREN8, "--objective", "points", "--method", "exhaustive", "--measure",
            "residual", "--max-force", "5e4", "--json"]
    assert main(["search", *args, "-u", "2"]) == 0
    two = json.loads(capsys.readouterr().out)
    assert two["measure"] == "residual" and two["unit"] == "m"
    assert set(two["bounds"].values()) == {5e4}
    require = two["objective"] * 1.0001
    assert main(["search", *args, "-u", "4", "--require", str(require)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["required"]["u"] == out["u"] <= 2 and out["required"]["value"] <= require
    assert main(["search", *args[:-1], "-u", "2", "--require", "1e-9"]) == 0
    text = capsys.readouterr().out
    assert "not met up to u = 2" in text
    assert main(["search", WARREN8, "-u", "2", "--require", "1e-3"]) == 2
    assert "--measure residual" in capsys.readouterr().err


def test_large_placements_and_lazy_storage_with_limits():
    """u = 12 and 16 links (a box QP per item of that size), against box_qp item by item;
    and a lazy scenario set gives the dense values."""
    from vgtcore.correction.bounded import bounded_beta
    model = twin_truss()
    coords = configurations(model, 2)
    limits = limits_of(model, seed=11)
    dense = build_scenarios(model, coords, objective="points", n_jobs=1, limits=limits)
    lazy = build_scenarios(model, coords, objective="points", n_jobs=1, limits=limits,
                           storage="lazy", cache_bytes=2**20)
    rng = np.random.default_rng(6)
    for u in (12, 16):
        X = np.sort(np.argsort(rng.random((6, model.n_rods)), axis=1)[:, :u], axis=1)
        beta = Problem(dense, u).objective().beta(X)
        for p, S in enumerate(X):
            for m in range(dense.n_configurations):
                ref = bounded_beta(dense.Phi[m][np.ix_(S, S)], dense.g[m][:, S],
                                   dense.twoV[m], dense.bounds[m, S])
                np.testing.assert_allclose(beta[p, m], ref, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(Problem(lazy, u).objective().beta(X), beta, rtol=1e-12,
                                   atol=1e-14)
