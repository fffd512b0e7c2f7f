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
