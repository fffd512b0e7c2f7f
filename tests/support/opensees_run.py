"""Run OpenSeesPy in a child process and read back JSON (test helper).

OpenSees prints "Process 0 Terminating" and the like when it exits and can swallow pytest's
summary, so no test imports ``openseespy`` into pytest's own process: every OpenSees
computation is a script run with ``sys.executable``, its input (if any) as JSON on stdin, its
result as one JSON object on stdout. The ``test`` extra installs openseespy, so a Python where
it cannot be imported fails the test (with the reason), it never skips it.
"""

from __future__ import annotations

import functools
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

#: seconds one OpenSees script may take
TIMEOUT_S = 300


@functools.cache
def _import_failure() -> str | None:
    """Why ``import openseespy.opensees`` fails in a child Python (None: it works)."""
    done = subprocess.run([sys.executable, "-c", "import openseespy.opensees"],
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    if done.returncode == 0:
        return None
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    return lines[-1] if lines else f"exit code {done.returncode}"


def require_openseespy() -> None:
    """Fail the test (not skip it) when openseespy cannot be imported."""
    why = _import_failure()
    if why is not None:
        pytest.fail(f"openseespy cannot be imported by {sys.executable}: {why} (the test extra "
                    f"installs it: pip install -e '.[test]'; on Linux it also needs Debian's "
                    f"libblas3 and liblapack3)", pytrace=False)


def run_opensees(script, data=None) -> dict:
    """Run ``script`` (a path to a Python file, or its source text) in a child Python with
    ``data`` as JSON on stdin; the JSON object it prints on stdout."""
    require_openseespy()
    argv = [sys.executable, str(script)] if isinstance(script, Path) else \
        [sys.executable, "-c", script]
    done = subprocess.run(argv, input=None if data is None else json.dumps(data),
                          capture_output=True, text=True, timeout=TIMEOUT_S)
    assert done.returncode == 0, f"the OpenSees script failed:\n{done.stderr}"
    try:
        return json.loads(done.stdout)
    except json.JSONDecodeError as exc:
        raise AssertionError(f"the OpenSees script printed no JSON ({exc}):\n"
                             f"{done.stdout[-2000:]}\n{done.stderr[-2000:]}") from None


#: the linear statics of a 3D truss in OpenSeesPy, once per set of initial strains (stdin:
#: the truss as JSON; stdout: per set the displacements, axial forces and reactions)
TRUSS_STATICS = """
import json, sys
import openseespy.opensees as ops
m = json.load(sys.stdin)
out = []
for eps0 in m["eps0"]:
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 3)
    for i, (x, fixed) in enumerate(zip(m["coords"], m["fixed"])):
        ops.node(i + 1, *x)
        if any(fixed):
            ops.fix(i + 1, *fixed)
    for i, ((a, b), E, A, e) in enumerate(zip(m["rods"], m["E"], m["A"], eps0)):
        ops.uniaxialMaterial("Elastic", 2 * i + 1, E)
        ops.uniaxialMaterial("InitStrainMaterial", 2 * i + 2, 2 * i + 1, e)
        ops.element("Truss", i + 1, a + 1, b + 1, A, 2 * i + 2)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    for i, force in m["loads"]:
        ops.load(i + 1, *force)
    for cmd, args in (("system", ("FullGeneral",)), ("numberer", ("Plain",)),
                      ("constraints", ("Plain",)), ("integrator", ("LoadControl", 1.0)),
                      ("algorithm", ("Linear",)), ("analysis", ("Static",))):
        getattr(ops, cmd)(*args)
    assert ops.analyze(1) == 0
    ops.reactions()
    n, b = len(m["coords"]), len(m["rods"])
    out.append({"delta": [ops.nodeDisp(i + 1) for i in range(n)],
                "N": [ops.eleResponse(i + 1, "axialForce")[0] for i in range(b)],
                "R": [ops.nodeReaction(i + 1) for i in range(n)]})
ops.wipe()
print(json.dumps(out))
"""


def truss_statics(model, forces, elongations) -> list[dict]:
    """The statics of ``model`` (3D) by OpenSees under nodal ``forces`` (n_nodes, 3), once
    per array of free elongations in ``elongations`` (each (b,), e.g. a case's e⁰, or e⁰
    plus the links' strokes): per array ``{"delta", "N", "R"}`` (displacements (n, 3),
    axial forces (b,), reactions (n, 3)). Truss elements on an Elastic material wrapped in
    InitStrainMaterial with initial strain −e/L (OpenSees' strain is ε + ε₀, vgt's
    N = k (elongation − e))."""
    data = {"coords": model.coords.tolist(), "fixed": model.fixed.astype(int).tolist(),
            "rods": model.rod_nodes.tolist(), "E": model.E.tolist(), "A": model.A.tolist(),
            "eps0": [(-np.asarray(e) / model.lengths).tolist() for e in elongations],
            "loads": [[int(i), forces[i].tolist()]
                      for i in np.flatnonzero(np.any(forces != 0, axis=1))]}
    return [{key: np.array(value) for key, value in state.items()}
            for state in run_opensees(TRUSS_STATICS, data)]
