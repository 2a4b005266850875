"""Compiled NLP functions: the C code CasADi generates for a solver's functions (the NLP's
objective, constraints and their derivatives, from the same expressions as formulations._nlp),
compiled once per user and structure (bat_opt.codegen) and loaded back into the same solver.

Opt-in (environment ``BAT_OPT_COMPILE=1``): measured on the default problem it makes one SQP
solve 0.13 ms instead of 0.17 ms of CPU (gcc -O2), and benchmarks/speed.py's ``nlp`` median
2.39 ms instead of 2.75 ms (about the machine's noise), for 0.8-3.4 s of compiling per
structure on first use (docs/measurements, "Speed"). The library is keyed by the structure, the solver
options, the versions and the source of the model and NLP modules. Without a C compiler, or
when compiling fails, there is no library and the solver interprets its functions as before
(:data:`last_failure` says why).
"""

from __future__ import annotations

import os
from pathlib import Path

from bat_opt import codegen
from bat_opt.codegen import cache_dir, compiler  # noqa: F401  (this module's public surface)

ENV = "BAT_OPT_COMPILE"
#: why the last :func:`library` call returned None ("" when it did not)
last_failure = ""


def enabled() -> bool:
    """Whether compiled NLP functions are asked for (``BAT_OPT_COMPILE=1``)."""
    return os.environ.get(ENV, "") == "1"


def _sources_digest() -> str:
    """Hash of the model and NLP source files: the expressions a library was generated from."""
    here = Path(__file__).resolve().parent
    return codegen.sources_digest(sorted((here.parent / "bat_opt" / "model").rglob("*.py")) + [here / "_nlp.py"])


def key(*parts) -> str:
    """The cache key of a library: the given parts (structure, solver, options), the versions of
    bat_opt and CasADi and the sources' digest."""
    return codegen.key(parts, _sources_digest())


def library(name: str, digest: str, make_solver) -> Path | None:
    """The compiled library of ``make_solver()``'s functions (an nlpsol), from the cache, else
    generated and compiled now; None if there is no compiler or compiling fails."""
    global last_failure

    def write(tmp: Path) -> Path:
        cwd = os.getcwd()
        os.chdir(tmp)   # generate_dependencies writes next to the working directory
        try:
            make_solver().generate_dependencies(f"{name}.c")
        finally:
            os.chdir(cwd)
        return tmp / f"{name}.c"

    path = codegen.build(name, digest, write)
    last_failure = codegen.last_failure
    return path
