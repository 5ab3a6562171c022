"""Where a result came from: the hash of its resolved configuration and the version of the code.

``config_hash`` hashes a canonical JSON of the config tree (frozen and ``flax.struct`` dataclasses, tuples,
numbers, paths, arrays) with the predictor and the map kind; ``code_version`` names the git commit (plus a
hash of uncommitted changes) or the package version; ``provenance`` summarises the rows behind a table.
"""
from __future__ import annotations

import dataclasses
import enum
import functools
import hashlib
import importlib.metadata
import json
import math
import subprocess
import types
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path, PurePath
from typing import Any

import numpy as np


def _canon(obj: object, where: str):
    """A JSON-able canonical form of a config tree; numbers compare as Python's == does (1 == 1.0)."""
    if obj is None or isinstance(obj, (bool, str)):
        return obj
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, enum.Enum):
        return {"__enum__": type(obj).__qualname__, "value": _canon(obj.value, where)}
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        if not math.isfinite(x):
            return {"__float__": repr(x)}
        return int(x) if x.is_integer() and abs(x) < 2 ** 53 else x
    if isinstance(obj, PurePath):
        return {"__path__": obj.as_posix()}
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):     # frozen and flax.struct dataclasses
        return {"__type__": type(obj).__qualname__,
                **{f.name: _canon(getattr(obj, f.name), f"{where}.{f.name}") for f in dataclasses.fields(obj)}}
    if isinstance(obj, (list, tuple)):
        return [_canon(v, f"{where}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, Mapping):
        if not all(isinstance(k, str) for k in obj):
            raise TypeError(f"config_hash: {where} has non-text keys {sorted(map(repr, obj))}")
        return {k: _canon(v, f"{where}[{k!r}]") for k, v in obj.items()}
    if isinstance(obj, (set, frozenset)):
        return {"__set__": sorted(json.dumps(_canon(v, where), sort_keys=True) for v in obj)}
    code = getattr(obj, "__code__", None)
    if callable(obj) and isinstance(code, types.CodeType):  # a stream's grid builder or predicate: name and code
        digest = hashlib.sha256(code.co_code + repr(code.co_consts).encode()).hexdigest()[:16]
        return {"__function__": f"{obj.__module__}.{obj.__qualname__}", "code": digest}
    if hasattr(obj, "__array__"):                                        # numpy / JAX arrays
        a = np.ascontiguousarray(np.asarray(obj))
        return {"__array__": a.dtype.str, "shape": list(a.shape), "sha256": hashlib.sha256(a.tobytes()).hexdigest()}
    raise TypeError(f"config_hash: {where} is a {type(obj).__name__}, which has no canonical form "
                    "(dataclasses, numbers, text, paths, enums, tuples, dicts, arrays and functions have one)")


def canonical_config(config, *, predictor, map_kind: str) -> str:
    """The canonical JSON of a resolved config (a dataclass tree, e.g. ``PlannerConfig``) with the predictor
    (a name or a config) and the map kind: sorted keys, no blanks, exact float reprs."""
    tree = {"config": _canon(config, type(config).__name__), "predictor": _canon(predictor, "predictor"),
            "map": _canon(map_kind, "map")}
    return json.dumps(tree, sort_keys=True, separators=(",", ":"), allow_nan=False)


def config_hash(config, *, predictor, map_kind: str) -> str:
    """16 hex digits of the sha256 of ``canonical_config``: equal configs give equal hashes in every process,
    any field change (nested ones too) another hash."""
    return hashlib.sha256(canonical_config(config, predictor=predictor, map_kind=map_kind).encode()).hexdigest()[:16]


def _git(root: Path, *args: str) -> bytes | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, timeout=20, check=False)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout if done.returncode == 0 else None


@functools.cache
def code_version(package_dir: str | Path | None = None) -> str:
    """The version of the code in ``package_dir`` (default: the installed ``ffjax`` package), once per process.

    In a git checkout: the commit's first 12 hex digits, plus ``-dirty.<8 hex>`` (a hash of the diff and the
    untracked files) when anything under the package differs from the commit. Elsewhere (an installed
    wheel): ``ffjax-<package version>``."""
    root = Path(package_dir) if package_dir is not None else Path(__file__).resolve().parents[1]
    commit = _git(root, "rev-parse", "HEAD")
    tracked = _git(root, "ls-files", "--error-unmatch", "--", "__init__.py")   # not a venv inside a repo
    if commit and tracked:
        version = commit.decode().strip()[:12]
        status = _git(root, "status", "--porcelain", "--", ".")
        if status is None or status.strip():
            digest = hashlib.sha256(_git(root, "diff", "HEAD", "--binary", "--", ".") or b"")
            untracked = (_git(root, "ls-files", "--others", "--exclude-standard", "-z", "--", ".") or b"").split(b"\0")
            for name in sorted(n for n in untracked if n):
                path = root / name.decode()
                digest.update(name + b"\0" + (path.read_bytes() if path.is_file() else b""))
            version += f"-dirty.{digest.hexdigest()[:8]}"
        return version
    try:
        return f"ffjax-{importlib.metadata.version('ffjax')}"
    except importlib.metadata.PackageNotFoundError:
        import ffjax
        return f"ffjax-{ffjax.__version__}"


@dataclasses.dataclass(frozen=True)
class Provenance:
    """What a table was computed from: rows per cell, code versions and configs (with their row counts)."""

    by: tuple[str, ...]
    n: dict            # cell (the ``by`` values; the value itself for one field) -> rows
    code_versions: dict
    config_hashes: dict

    def describe(self, expected: int | None = None) -> str:
        """One line per fact; ``expected``: rows each cell should have (cells with fewer are named)."""
        cells = ", ".join(f"{c} {k}" for c, k in self.n.items()) or "none"
        lines = [f"n per {'/'.join(self.by)}: {cells}"]
        short = {c: k for c, k in self.n.items() if expected is not None and k < expected}
        if short:
            lines.append(f"incomplete (fewer than {expected}): " + ", ".join(f"{c} {k}" for c, k in short.items()))
        for label, counts in (("code versions", self.code_versions), ("configs", self.config_hashes)):
            lines.append(f"{label}: " + (", ".join(f"{v} ({k} rows)" for v, k in counts.items()) or "none"))
        return "\n".join(lines)


def provenance(rows: Iterable[Mapping], by: tuple[str, ...] = ("scenario",)) -> Provenance:
    """The ``Provenance`` of the rows a table is computed from."""
    rows = list(rows)
    cell = (lambda r: r[by[0]]) if len(by) == 1 else (lambda r: tuple(r[b] for b in by))

    def count(key: Callable[[Mapping], Any]) -> dict:
        return dict(sorted(Counter(key(r) for r in rows).items(), key=lambda kv: str(kv[0])))

    return Provenance(tuple(by), count(cell), count(lambda r: r["code_version"]),
                      count(lambda r: r["config_hash"]))
