"""Example models built in code, shared by the tests and the benchmark scripts.

:mod:`vgtexamples.models` builds them with vgtcore's public API (a Warren truss, 3D towers,
the four-component VGT's configurations, load sets with random errors). It is not part of
the library: vgtcore, placement and vgtcli never import it (an import-linter contract).
"""
