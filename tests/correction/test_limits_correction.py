"""Force and stroke limits: the model keys, the bound b = min(F, k·e), and the bounded
correction of all three objectives against an independent solver.

The reference writes each objective as a least-squares problem ``½|R f + t|²`` of its own —
energy: R = Λ^½ Qᵀ U, t = Λ^½ Qᵀ δ from the eigen-decomposition K = Q Λ Qᵀ (eq 22);
points: R = ξ^½ U_c, t = ξ^½ δ_c (eqs 28-30); component: the same with k^e in local axes
(eqs 2-17) — and solves it with ``scipy.optimize.lsq_linear`` (BVLS), which shares no code
with ``vgtcore.correction.bounded``. The minimum-norm forces of dependent links are checked by SLSQP on
``min ½|x|²`` over the optimal set ``{x in the box : R x = R f*}``.
"""

import json

import numpy as np
import pytest
from scipy.optimize import lsq_linear, minimize

from vgtcli import main
from vgtcore import ModelError, Statics, load_model, model_from_dict, model_to_dict
from vgtcore.correction.components import build_components, local_rod_vectors
from vgtcore.correction.direct import correct, influence_matrix
from vgtcore.correction.limits import Limits
from vgtexamples.models import warren

RTOL = 1e-10


def twin_truss():
    """The 4-bay cross-braced Warren truss with components, plus ``D1twin`` on D1's nodes:
    two collinear links, so that a set holding both is dependent (Φ_SS singular)."""
    data = model_to_dict(warren(bays=4, components=True))
    data["rods"].append(dict(next(r for r in data["rods"] if r["id"] == "D1"), id="D1twin"))
    return model_from_dict(data, source="twin")


@pytest.fixture(scope="module")
def statics():
    return Statics(twin_truss())


def factor(M):
    """R with RᵀR = M for a symmetric PSD M (eigen-decomposition)."""
    w, Q = np.linalg.eigh(0.5 * (M + M.T))
    return np.sqrt(np.clip(w, 0, None))[:, None] * Q.T


def least_squares_terms(statics, case, links, objective):
    """[(R, t, positions of the links it acts on)]: one term per least-squares problem whose
    sum is the objective's residual ``v`` (one term; one per component for "component")."""
    model = statics.model
    S = model.rod_indices(links)
    delta = statics.displacements(case)
    if objective == "energy":
        R = factor(statics.K.toarray())
        return [(R @ influence_matrix(statics, S), R @ delta, np.arange(S.size))]
    if objective == "points":
        dofs, w = model.precision_dofs()
        U = influence_matrix(statics, S)
        return [(np.sqrt(w)[:, None] * U[dofs], np.sqrt(w) * delta[dofs], np.arange(S.size))]
    terms = []
    for comp in build_components(model).values():
        mine = np.flatnonzero(np.isin(S, comp.rods))
        if mine.size:
            _, d = comp.split(comp.to_local(delta))
            U = comp.pinv_apply(local_rod_vectors(comp, model, S[mine]))
            R = factor(comp.k)
            terms.append((R @ U, R @ d, mine))
    return terms


def reference(statics, case, links, objective, bound):
    """(v*, forces) by BVLS, the minimum-norm split of dependent links by SLSQP."""
    f = np.zeros(len(links))
    value = 0.0
    for R, t, mine in least_squares_terms(statics, case, links, objective):
        c = bound[mine]
        x = lsq_linear(R, -t, bounds=(-c, c), method="bvls", tol=1e-15, max_iter=2000).x
        # R y = R x  ⇔  V_rᵀ y = V_rᵀ x over the right singular vectors of range(Rᵀ)
        _, sv, Vt = np.linalg.svd(R, full_matrices=False)
        E = Vt[sv > 1e-9 * sv.max()]
        scale = np.abs(x).max() or 1.0
        target = E @ x / scale
        res = minimize(lambda y: 0.5 * y @ y, x / scale, jac=lambda y: y, method="SLSQP",
                       bounds=list(zip(-c / scale, c / scale)),
                       constraints=[{"type": "eq", "fun": lambda y: E @ y - target,
                                     "jac": lambda y: E}],
                       options={"ftol": 1e-16, "maxiter": 500})
        f[mine] = res.x * scale
        value += 0.5 * float(np.sum((R @ x + t) ** 2))
    return value, f


CASES = [("energy", ("D1", "D1twin", "T2")), ("energy", ("B0", "V3", "X2", "T1")),
         ("energy", ("D0", "D1", "D1twin", "V2", "B3")),
         ("points", ("V1", "D2", "T3")), ("points", ("D1", "D1twin", "B2", "X3")),
         ("points", ("B0", "T1", "V2", "D3", "X0", "B3")),          # 6 links, 3 point DOFs
         ("component", ("D1", "D1twin", "T2", "X3")), ("component", ("B0", "V2", "T3"))]


@pytest.mark.parametrize("objective,links", CASES)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bounded_correction_equals_bvls_with_the_minimum_norm_split(statics, objective, links,
                                                                      seed):
    model = statics.model
    S = model.rod_indices(links)
    case = ("F1", "F2")[seed % 2]
    free = correct(statics, case, links, objective)
    rng = np.random.default_rng(seed)
    need = np.abs(free.forces).max()
    # a force limit on some links, a stroke limit on others, both on the rest: some bind
    force = rng.uniform(0.1, 1.2, S.size) * need
    stroke = rng.uniform(0.1, 1.2, S.size) * need / model.axial_stiffness[S]
    kind = rng.integers(0, 3, S.size)
    rods = {r: ({"max_force": F} if k == 0 else {"max_stroke": e} if k == 1
                else {"max_force": F, "max_stroke": e})
            for r, F, e, k in zip(links, force, stroke, kind)}
    limits = Limits.of(model, rods=rods)
    res = correct(statics, case, links, objective, limits=limits)
    bound = np.minimum(np.where(kind == 1, np.inf, force),
                       np.where(kind == 0, np.inf, stroke * model.axial_stiffness[S]))
    np.testing.assert_allclose(res.bounds, bound, rtol=1e-15)
    value, f = reference(statics, case, links, objective, bound)
    assert res.energy_after == pytest.approx(value, rel=RTOL, abs=1e-14 * res.energy_before)
    assert res.beta_unbounded == free.beta and res.beta >= free.beta - 1e-12
    np.testing.assert_allclose(res.forces, f, rtol=0, atol=1e-6 * need)
    assert np.all(np.abs(res.forces) <= bound)
    np.testing.assert_allclose(res.strokes, res.forces / model.axial_stiffness[S], rtol=1e-14)
    # active_bounds names the limit a link sits at, and only those
    at = np.isclose(np.abs(res.forces), bound, rtol=1e-12)
    for a, hit, F, _e, r in zip(res.active_bounds, at, force, stroke, S):
        if not hit:
            assert a is None
        elif a is not None:
            assert a == ("force" if bound[list(S).index(r)] == F else "stroke")
    assert any(a is not None for a in res.active_bounds) or np.allclose(res.beta, free.beta)


def test_twin_links_share_a_limited_force(statics):
    """Two collinear links under one force limit each: the minimum-norm optimum gives them
    the same force, and together they do what one link of twice the limit does."""
    one = correct(statics, "F2", ("D1", "T2"), "energy")
    c = 0.3 * abs(one.forces[0])
    rods = {"D1": {"max_force": c}, "D1twin": {"max_force": c}}
    pair = correct(statics, "F2", ("D1", "D1twin", "T2"), "energy",
                   limits=Limits.of(statics.model, rods=rods))
    alone = correct(statics, "F2", ("D1", "T2"), "energy",
                    limits=Limits.of(statics.model, rods={"D1": {"max_force": 2 * c}}))
    assert pair.forces[0] == pytest.approx(pair.forces[1], rel=1e-9)
    assert pair.forces[0] + pair.forces[1] == pytest.approx(alone.forces[0], rel=1e-9)
    assert pair.beta == pytest.approx(alone.beta, rel=1e-10)
    assert pair.active_bounds[:2] == ("force", "force")


def test_the_model_file_carries_limits_and_the_bound_is_the_smaller_one(tmp_path):
    data = model_to_dict(warren(bays=2))
    data["defaults"] = {"E": 2.1e11, "A": 1e-5, "max_stroke": 1e-4}
    for rod in data["rods"]:
        del rod["E"], rod["A"]
    data["rods"][0]["max_force"] = 100.0
    data["rods"][1]["max_stroke"] = 2e-3
    model = model_from_dict(data, source="m.toml")
    k = model.E * model.A / model.lengths
    limits = Limits.of(model)
    np.testing.assert_array_equal(limits.max_force[1:], np.inf)
    assert limits.max_stroke[1] == 2e-3 and np.all(limits.max_stroke[2:] == 1e-4)
    rods = np.arange(model.n_rods)
    expected = np.minimum(limits.max_force, k * limits.max_stroke)
    np.testing.assert_allclose(limits.bounds(model, rods), expected, rtol=1e-15)
    assert limits.kinds(model, [0, 1]) == ("force" if 100.0 <= k[0] * 1e-4 else "stroke",
                                           "stroke")
    # the file form keeps them, overrides replace them, and no limit is no bound
    again = model_from_dict(model_to_dict(model), source="again")
    np.testing.assert_array_equal(Limits.of(again).max_stroke, limits.max_stroke)
    over = Limits.of(model, max_force=5.0, rods={"B0": {"max_stroke": 1.0}})
    assert np.all(over.max_force == 5.0) and over.max_stroke[model.rod_index("B0")] == 1.0
    assert not Limits.of(warren(bays=2)).limited(np.arange(model.n_rods))


@pytest.mark.parametrize("change,message", [
    (lambda d: d["rods"][0].update(max_force=-1.0), "rod 'B0': max_force must be positive"),
    (lambda d: d["defaults"].update(max_stroke="1 mm"), "max_stroke must be a number"),
    (lambda d: d["defaults"].update(max_speed=1.0), "unknown key 'max_speed'"),
])
def test_bad_limits_in_a_model_file_are_one_line_errors(change, message):
    data = model_to_dict(warren(bays=2))
    data["defaults"] = {}
    change(data)
    with pytest.raises(ModelError, match=message) as info:
        model_from_dict(data, source="m.toml")
    assert "\n" not in str(info.value) and "m.toml" in str(info.value)
    with pytest.raises(ModelError, match="max_force must be a positive finite number"):
        Limits.of(warren(bays=2), max_force=0.0)
    with pytest.raises(ModelError, match="unknown rod 'nope'"):
        Limits.of(warren(bays=2), rods={"nope": {"max_force": 1.0}})


def test_vgt_correct_with_limits(tmp_path, capsys):
    model = "studies/models/warren8.toml"
    assert main(["correct", model, "--case", "F1+F2", "--links", "b5,t4,d3", "--json"]) == 0
    free = json.loads(capsys.readouterr().out)
    assert "beta_unbounded" not in free and "active_bounds" not in free   # unchanged output
    F = 0.5 * max(abs(f) for f in free["forces"].values())
    assert main(["correct", model, "--case", "F1+F2", "--links", "b5,t4,d3", "--json",
                 "--max-force", str(F), "--max-stroke", "1e-3"]) == 0
    out = json.loads(capsys.readouterr().out)
    res = correct(Statics(load_model(model)), "F1+F2", ("b5", "t4", "d3"), max_force=F,
                  max_stroke=1e-3)
    assert out["beta"] == res.beta and out["beta_unbounded"] == free["beta"]
    assert out["forces"] == dict(zip(res.links, res.forces.tolist()))
    assert out["active_bounds"] == dict(zip(res.links, res.active_bounds))
    assert set(out["active_bounds"].values()) <= {"force", "stroke", None}
    assert any(out["active_bounds"].values()) and out["beta"] > free["beta"]
    for link, f in out["forces"].items():
        assert abs(f) <= out["bounds"][link] * (1 + 1e-15)
        assert abs(out["strokes"][link]) <= 1e-3 * (1 + 1e-12)
    # the model's own limits apply without a flag
    data = model_to_dict(load_model(model))
    data.setdefault("defaults", {})["max_force"] = F
    path = tmp_path / "limited.json"
    path.write_text(json.dumps(data), encoding="utf-8")
    assert main(["correct", str(path), "--case", "F1+F2", "--links", "b5,t4,d3", "--json"]) == 0
    own = json.loads(capsys.readouterr().out)
    assert max(abs(f) for f in own["forces"].values()) <= F * (1 + 1e-15)
    assert own["beta_unbounded"] == free["beta"]
    assert main(["correct", model, "--case", "F1", "--links", "b5", "--max-stroke", "0"]) == 2
    assert "--max-stroke: expected a positive number" in capsys.readouterr().err
