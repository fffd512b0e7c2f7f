"""vgtcli: the ``vgt`` command line.

The mechanics commands (:mod:`vgtcli.mechanics`: check, static, correct;
:mod:`vgtcli.position`: direct, inverse, kinematics), the quick placement search
(:mod:`vgtcli.search`) and the placement campaigns (:mod:`vgtcli.place`: place, report).
A Ctrl-C while the modules load ends with ``vgt: interrupted`` (:mod:`vgtcli.interrupts`).
"""

from vgtcli.interrupts import during_startup

with during_startup():
    from vgtcli.main import main

__all__ = ["main"]
