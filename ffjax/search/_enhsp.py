"""ENHSP as an external oracle (tests, benchmarks): the jar shipped in ``up-enhsp``, called directly.

Problems are written to a temporary folder; ENHSP saves its plan with ``-sp`` and we read that file
(never its stdout). The plan's cost is recomputed by our own ``validate_plan``.
"""
from __future__ import annotations

import importlib.util
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from ffjax.search._model import Problem
from ffjax.search._sexpr import PDDLError, SList, read_sexpr
from ffjax.search._validate import validate_plan
from ffjax.search._write import write_domain, write_problem

__all__ = ["EnhspResult", "enhsp_available", "enhsp_jar", "run_enhsp"]


def enhsp_jar() -> Path | None:
    """Path of ``enhsp.jar`` inside the installed ``up_enhsp`` package, or ``None``."""
    spec = importlib.util.find_spec("up_enhsp")
    if spec is None or not spec.submodule_search_locations:
        return None
    jar = Path(list(spec.submodule_search_locations)[0]) / "ENHSP" / "enhsp.jar"
    return jar if jar.is_file() else None


def enhsp_available() -> bool:
    """True when both ``java`` and the ENHSP jar are present."""
    return shutil.which("java") is not None and enhsp_jar() is not None


@dataclass(frozen=True)
class EnhspResult:
    status: str  # "solved" | "unsolvable" (ENHSP ran and saved no plan)
    plan: tuple[tuple[str, tuple[str, ...]], ...]
    cost: float  # our validator's cost of ENHSP's plan (inf when unsolved)
    wall_time: float  # seconds, JVM start included


def _read_plan(text: str) -> tuple[tuple[str, tuple[str, ...]], ...]:
    steps = []
    for line in text.splitlines():
        line = line.split(";", 1)[0].strip()
        if not line:
            continue
        node = read_sexpr(line[line.index("("):] if "(" in line else line, source="enhsp plan")
        if not isinstance(node, SList) or not node or isinstance(node[0], SList):
            raise PDDLError(f"unexpected plan line {line!r}", source="enhsp plan")
        steps.append((str(node[0]), tuple(str(a) for a in node[1:])))
    return tuple(steps)


def run_enhsp(problem: Problem, *, planner: str = "opt-hrmax", timeout: float = 120.0) -> EnhspResult:
    """Solve ``problem`` with ENHSP (``-planner opt-hrmax`` is cost-optimal). Raises if it fails to run."""
    jar, java = enhsp_jar(), shutil.which("java")
    if jar is None or java is None:
        raise RuntimeError("ENHSP needs java and the up-enhsp package (enhsp.jar)")
    with tempfile.TemporaryDirectory(prefix="ffjax_enhsp_") as tmp:
        folder = Path(tmp)
        (folder / "domain.pddl").write_text(write_domain(problem.domain))
        (folder / "problem.pddl").write_text(write_problem(problem))
        plan_file = folder / "plan.txt"
        cmd = [java, "-jar", str(jar), "-o", str(folder / "domain.pddl"), "-f", str(folder / "problem.pddl"),
               "-planner", planner, "-sp", str(plan_file)]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"ENHSP exited with {proc.returncode}: {proc.stderr[-2000:] or proc.stdout[-2000:]}")
        if not plan_file.is_file():
            return EnhspResult("unsolvable", (), float("inf"), wall)
        plan = _read_plan(plan_file.read_text())
    ok, cost, message = validate_plan(problem, plan)
    if not ok:
        raise RuntimeError(f"ENHSP returned a plan our validator rejects: {message}")
    return EnhspResult("solved", plan, cost, wall)
