"""Start states and end-condition grids (the grid builders are pure ``jnp``, usable inside jit)."""
from __future__ import annotations

from collections.abc import Sequence

import jax
import jax.core
import jax.numpy as jnp
import numpy as np
from flax import struct
from jax.typing import ArrayLike

_START_FIELDS = ("s", "ds", "dds", "l", "dl", "ddl")
_GRID_FIELDS = ("T", "quintic_lon", "s_end", "v_end", "a_end", "l_end", "v_desired", "l_desired", "lat_stretch",
                "ramp_lon", "ramp_jerk", "ramp_acc")
_BOOL_FIELDS = ("quintic_lon", "lat_stretch", "ramp_lon")
_OPTIONAL = {"lat_stretch": False, "ramp_lon": False, "ramp_jerk": 1.0, "ramp_acc": 1.0}


@struct.dataclass
class FrenetStart:
    """Initial Frenet state: ``s`` m, ``ds`` m/s, ``dds`` m/s², ``l`` m, ``dl`` m/s, ``ddl`` m/s².

    Fields are float32 scalars ``[]``, or ``[B]`` for a batch made with `stack`
    (then ``jax.vmap`` the sampler over it). Time derivatives, not arclength ones.
    """

    s: ArrayLike
    ds: ArrayLike
    dds: ArrayLike
    l: ArrayLike  # noqa: E741
    dl: ArrayLike
    ddl: ArrayLike

    @classmethod
    def create(cls, *, s, ds, dds, l, dl, ddl) -> FrenetStart:  # noqa: E741
        """Validated float32 start (keyword-only). Raises ValueError naming a NaN/inf field."""
        values = {}
        for name, value in zip(_START_FIELDS, (s, ds, dds, l, dl, ddl)):
            arr = np.asarray(value, dtype=np.float64)
            if arr.shape != ():
                raise ValueError(f"FrenetStart: {name} must be a scalar, got shape {arr.shape}")
            if not np.isfinite(arr):
                raise ValueError(f"FrenetStart: {name} is not finite ({arr!r})")
            values[name] = jnp.asarray(arr, dtype=jnp.float32)
        return cls(**values)

    @staticmethod
    def stack(starts: Sequence[FrenetStart]) -> FrenetStart:
        """Stacks B starts into one with ``[B]`` fields (for ``jax.vmap``)."""
        if not starts:
            raise ValueError("FrenetStart.stack: starts is empty")
        return jax.tree.map(lambda *xs: jnp.stack(xs), *starts)


@struct.dataclass
class EndGrid:
    """End conditions of N candidates, every field ``[N]``.

    Attributes:
      T: horizon, s (> 0).
      quintic_lon: True = quintic longitudinal to (s_end, v_end, a_end) at T
        (stop at a line, follow a leader at a gap); False = quartic velocity
        keeping to (v_end, a_end) at T, ``s_end`` ignored.
      s_end: target arclength at T, **absolute** path coordinate, m.
      v_end: target ṡ at T, m/s.   a_end: target s̈ at T, m/s².
      l_end: lateral target at T, m (reached with l̇ = l̈ = 0).
      v_desired, l_desired: cost targets of the end errors, m/s and m.
      lat_stretch: True = the lateral duration may exceed T to keep the lateral jerk at
        ``SamplingConfig.lat_jerk_target`` (a comfortable lane change); False = the
        lateral target is reached at T (optional in ``create``, default False).
      ramp_lon: True = a jerk-limited speed change instead of a polynomial (`ramp_grid`):
        from the start's (ṡ, s̈) to ṡ = ``v_end``, s̈ = 0 in the least time with
        |s‴| ≤ ``ramp_jerk`` (m/s³) and |s̈| ≤ min(``ramp_acc``, ``SamplingConfig.a_max`` − 1e-3)
        (m/s²), then on at
        ``v_end``; ``quintic_lon``, ``s_end`` and ``a_end`` are ignored (optional in
        ``create``: default False, with ramp_jerk = ramp_acc = 1).
    """

    T: jax.Array
    quintic_lon: jax.Array
    s_end: jax.Array
    v_end: jax.Array
    a_end: jax.Array
    l_end: jax.Array
    v_desired: jax.Array
    l_desired: jax.Array
    lat_stretch: jax.Array
    ramp_lon: jax.Array
    ramp_jerk: jax.Array
    ramp_acc: jax.Array

    @property
    def size(self) -> int:
        """N, the number of candidates."""
        return self.T.shape[0]

    @classmethod
    def create(cls, **fields) -> EndGrid:
        """Validated grid from equal-length 1-D arrays (see class doc).

        Raises:
          ValueError: naming the field, for a missing field, shapes that are not
            one common ``[N]``, NaN/inf values, or a non-positive horizon T.
        """
        fields = {**{k: np.full(np.shape(fields.get("T", 0.0)), v) for k, v in _OPTIONAL.items()
                     if k not in fields}, **fields}
        missing = set(_GRID_FIELDS) - set(fields)
        if missing or set(fields) - set(_GRID_FIELDS):
            raise ValueError(f"EndGrid: fields must be {_GRID_FIELDS}, got {sorted(fields)}")
        arrays = {name: np.asarray(fields[name]) for name in _GRID_FIELDS}
        shapes = {name: arr.shape for name, arr in arrays.items()}
        if len(set(shapes.values())) != 1 or len(shapes["T"]) != 1:
            raise ValueError(f"EndGrid: every field must have one common shape [N], got {shapes}")
        for name, arr in arrays.items():
            if name not in _BOOL_FIELDS and not np.all(np.isfinite(arr.astype(np.float64))):
                raise ValueError(f"EndGrid: {name} contains NaN or inf")
        if not np.all(arrays["T"] > 0):
            raise ValueError(f"EndGrid: non-positive horizon T (min {arrays['T'].min()!r} s)")
        ramp = arrays["ramp_lon"].astype(bool)
        for name in ("ramp_jerk", "ramp_acc"):
            if not np.all(arrays[name][ramp] > 0):
                raise ValueError(f"EndGrid: {name} must be > 0 for ramp candidates (min "
                                 f"{arrays[name][ramp].min()!r})")
        out = {name: jnp.asarray(arr, dtype=jnp.float32) for name, arr in arrays.items()}
        out.update({name: jnp.asarray(arrays[name], dtype=bool) for name in _BOOL_FIELDS})
        return cls(**out)


def _is_concrete(*values) -> bool:
    return not any(isinstance(leaf, jax.core.Tracer) for leaf in jax.tree.leaves(values))


def _axis(name: str, values) -> jax.Array:
    """A grid axis as a float32 ``[n]`` array (a scalar becomes ``[1]``)."""
    arr = jnp.atleast_1d(jnp.asarray(values, dtype=jnp.float32))
    if arr.ndim != 1 or arr.size == 0:
        raise ValueError(f"{name} must be a non-empty scalar or 1-D array, got shape {arr.shape}")
    return arr


def _end_grid(**fields) -> EndGrid:
    """The grid of ``fields``: validated by ``EndGrid.create`` when concrete, as is under a trace."""
    if _is_concrete(fields):
        return EndGrid.create(**fields)
    return EndGrid(**fields)


def _full(value, n: int) -> jax.Array:
    return jnp.broadcast_to(jnp.asarray(value, jnp.float32), (n,))


def velocity_keeping_grid(v_end, l_end, T, *, v_desired, l_desired, a_end=0.0, lat_stretch: bool = False) -> EndGrid:
    """Quartic longitudinal candidates: product of end speeds × lateral targets × horizons.

    Pure ``jnp`` (float32): traceable inside jit/vmap (the streams build their grids with it),
    validated like ``EndGrid.create`` when called with concrete values.

    Args:
      v_end: ``[Nv]`` end speeds ṡ(T), m/s.
      l_end: ``[Nl]`` lateral targets, m (lane centres and offsets around them).
      T: ``[Nt]`` horizons, s.
      v_desired, l_desired: scalar cost targets, m/s and m.
      a_end: scalar end acceleration s̈(T), m/s².
      lat_stretch: whether the lateral durations may stretch (``EndGrid.lat_stretch``).

    Returns:
      EndGrid of N = Nv·Nl·Nt candidates, ordered with T slowest, then l, then v.
    """
    tt, ll, vv = jnp.meshgrid(_axis("T", T), _axis("l_end", l_end), _axis("v_end", v_end),
                              indexing="ij")
    n = tt.size
    return _end_grid(T=tt.ravel(), quintic_lon=jnp.full((n,), False), s_end=_full(0.0, n),
                     v_end=vv.ravel(), a_end=_full(a_end, n), l_end=ll.ravel(),
                     v_desired=_full(v_desired, n), l_desired=_full(l_desired, n),
                     lat_stretch=jnp.full((n,), lat_stretch), **_no_ramp(n))


def ramp_grid(v_end, l_end, T, *, jerk, acc, v_desired, l_desired) -> EndGrid:
    """Jerk-limited speed changes (``EndGrid.ramp_lon``): product of end speeds × lateral targets × horizons.

    Args:
      v_end: ``[Nv]`` target speeds ṡ, m/s (0: a stop).
      l_end: ``[Nl]`` lateral targets, m.
      T: ``[Nt]`` horizons, s: the lateral quintic's duration and the time of the end state (the
        speed change itself runs over the whole grid, however long it takes).
      jerk, acc: the profile's jerk and acceleration limits, m/s³ and m/s² (> 0): scalars, or ``[Nt]``
        paired with the horizons (several profiles at one horizon).
      v_desired, l_desired: scalar cost targets.

    Returns:
      EndGrid of N = Nv·Nl·Nt candidates, ordered like `velocity_keeping_grid`.
    """
    T = _axis("T", T)
    jerk_t, acc_t = (jnp.broadcast_to(jnp.asarray(x, jnp.float32), T.shape) for x in (jerk, acc))
    tt, ll, vv = jnp.meshgrid(T, _axis("l_end", l_end), _axis("v_end", v_end), indexing="ij")
    n = tt.size
    per_t = lambda x: jnp.broadcast_to(x[:, None, None], tt.shape).ravel()  # noqa: E731
    return _end_grid(T=tt.ravel(), quintic_lon=jnp.full((n,), False), s_end=_full(0.0, n),
                     v_end=vv.ravel(), a_end=_full(0.0, n), l_end=ll.ravel(),
                     v_desired=_full(v_desired, n), l_desired=_full(l_desired, n),
                     lat_stretch=jnp.full((n,), False), ramp_lon=jnp.full((n,), True),
                     ramp_jerk=per_t(jerk_t), ramp_acc=per_t(acc_t))


def _no_ramp(n: int) -> dict:
    """The ``EndGrid`` ramp fields of ``n`` polynomial candidates."""
    return dict(ramp_lon=jnp.full((n,), False), ramp_jerk=_full(1.0, n), ramp_acc=_full(1.0, n))


def position_grid(s_end, v_end, l_end, T, *, v_desired, l_desired, a_end=0.0,
                  s_rate: float | jax.Array = 0.0) -> EndGrid:
    """Quintic longitudinal candidates: product of positions × speeds × lateral targets × horizons.

    The target arclength of a candidate with horizon T is ``s_end + s_rate·T``
    (absolute path coordinate): a stop line is ``s_end = s_line, v_end = 0``; a
    leader at s_lead driving at v_lead, followed at a gap g, is
    ``s_end = s_lead − g, s_rate = v_lead, v_end = v_lead``. Pure ``jnp`` like
    `velocity_keeping_grid`.

    Args:
      s_end: ``[Ns]`` target arclengths at T = 0 (absolute), m.
      v_end: ``[Nv]`` end speeds, m/s.   l_end: ``[Nl]`` lateral targets, m.
      T: ``[Nt]`` horizons, s.
      v_desired, l_desired: scalar cost targets.   a_end: scalar, m/s².
      s_rate: scalar speed of the target point, m/s.

    Returns:
      EndGrid of N = Ns·Nv·Nl·Nt candidates, T slowest, then l, v, s fastest.
    """
    tt, ll, vv, ss = jnp.meshgrid(_axis("T", T), _axis("l_end", l_end), _axis("v_end", v_end),
                                  _axis("s_end", s_end), indexing="ij")
    n = tt.size
    return _end_grid(T=tt.ravel(), quintic_lon=jnp.full((n,), True),
                     s_end=(ss + s_rate * tt).ravel(), v_end=vv.ravel(),
                     a_end=_full(a_end, n), l_end=ll.ravel(),
                     v_desired=_full(v_desired, n), l_desired=_full(l_desired, n),
                     lat_stretch=jnp.full((n,), False), **_no_ramp(n))


def concat_grids(*grids: EndGrid) -> EndGrid:
    """One grid with the candidates of ``grids`` in order (N = sum of sizes; traceable)."""
    if not grids:
        raise ValueError("concat_grids: no grids given")
    return jax.tree.map(lambda *xs: jnp.concatenate(xs), *grids)


def select_grid(condition, if_true: EndGrid, if_false: EndGrid) -> EndGrid:
    """Per field ``where(condition, if_true, if_false)``: two same-size grids, one chosen by a traced
    scalar bool (a stream whose grid depends on the situation keeps one static size)."""
    return jax.tree.map(lambda a, b: jnp.where(condition, a, b), if_true, if_false)
