"""Dynamic obstacles as arrays: full tracks, past histories, resampling."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from commonroad.scenario.scenario import Scenario

from ._errors import ScenarioError

__all__ = ["ObstacleTrack", "obstacle_tracks", "ObstacleHistory", "histories", "speed_consistency", "derived_speed",
           "SPEED_TOLERANCE", "speeds_disagree"]


@dataclass(frozen=True, eq=False)
class ObstacleTrack:
    """One obstacle's trajectory on a uniform time grid.

    Attributes:
        obstacle_id: CommonRoad id.
        t: ``[T]`` time, s (``t[i] = t[0] + i*dt``).
        x, y: ``[T]`` centre position, m. yaw: ``[T]`` rad (unwrapped).
        v: ``[T]`` speed, m/s. a: ``[T]`` acceleration, m/s².
        length, width: footprint, m.
    """

    obstacle_id: int
    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    a: np.ndarray
    length: float
    width: float

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0]) if len(self.t) > 1 else 0.0

    def resample(self, dt: float) -> "ObstacleTrack":
        """Linear interpolation onto a grid of step ``dt`` covering the same time span."""
        if dt <= 0:
            raise ValueError(f"dt must be positive, got {dt}")
        n = int(np.floor((self.t[-1] - self.t[0]) / dt + 1e-9)) + 1
        t = self.t[0] + dt * np.arange(n)
        f = {k: np.interp(t, self.t, getattr(self, k)) for k in ("x", "y", "yaw", "v", "a")}
        return ObstacleTrack(self.obstacle_id, t, length=self.length, width=self.width, **f)

    def state_at(self, time: float) -> dict[str, float]:
        """Interpolated state at ``time``; NaN outside the track."""
        if time < self.t[0] - 1e-9 or time > self.t[-1] + 1e-9:
            return {k: float("nan") for k in ("x", "y", "yaw", "v", "a")}
        return {k: float(np.interp(time, self.t, getattr(self, k))) for k in ("x", "y", "yaw", "v", "a")}


def _without_repeated_steps(obstacle_id, states: list) -> list:
    """``states`` without a state that repeats the previous one's time step at the same pose (some files, e.g.
    OSC_CutIn-1_2, start the trajectory at the initial state's own step); a repeated step at another pose is
    an error naming the obstacle and the step."""
    kept = states[:1]
    for state in states[1:]:
        last = kept[-1]
        if state.time_step != last.time_step:
            kept.append(state)
            continue
        same = np.allclose(np.asarray(state.position, float), np.asarray(last.position, float), atol=1e-6) and \
            np.isclose(float(getattr(state, "orientation", 0.0)), float(getattr(last, "orientation", 0.0)), atol=1e-6)
        if not same:
            raise ScenarioError(f"obstacle {obstacle_id}", f"time step {state.time_step} is given twice, at "
                                "different poses")
    return kept


def _track(obstacle, dt: float) -> ObstacleTrack:
    states = [obstacle.initial_state]
    prediction = getattr(obstacle, "prediction", None)
    if prediction is not None and hasattr(prediction, "trajectory"):
        states += list(prediction.trajectory.state_list)
    states = _without_repeated_steps(obstacle.obstacle_id, states)
    steps = np.array([s.time_step for s in states], dtype=float)
    xy = np.array([s.position for s in states], dtype=float)
    yaw = np.unwrap(np.array([getattr(s, "orientation", 0.0) for s in states], dtype=float))
    t = steps * dt
    if len(states) > 1 and not np.allclose(np.diff(steps), 1):
        raise ScenarioError(f"obstacle {obstacle.obstacle_id}", "time steps are not consecutive")
    if all(getattr(s, "velocity", None) is not None for s in states):
        v = np.array([s.velocity for s in states], dtype=float)
    elif len(states) > 1:
        v = np.linalg.norm(np.gradient(xy, dt, axis=0), axis=1)
    else:
        v = np.zeros(1)
    if all(getattr(s, "acceleration", None) is not None for s in states):
        a = np.array([s.acceleration for s in states], dtype=float)
    else:
        a = np.gradient(v, dt) if len(v) > 1 else np.zeros(1)
    shape = obstacle.obstacle_shape
    length = float(getattr(shape, "length", 0.0) or 0.0)
    width = float(getattr(shape, "width", 0.0) or 0.0)
    if length == 0.0 and hasattr(shape, "radius"):
        length = width = 2.0 * float(shape.radius)
    return ObstacleTrack(int(obstacle.obstacle_id), t, xy[:, 0], xy[:, 1], yaw, v, a, length, width)


def obstacle_tracks(scenario: Scenario, *, dt: float | None = None) -> list[ObstacleTrack]:
    """Every dynamic obstacle of ``scenario`` as an ``ObstacleTrack`` (at the scenario's dt, or resampled)."""
    tracks = [_track(o, float(scenario.dt)) for o in scenario.dynamic_obstacles]
    if dt is not None:
        tracks = [tr.resample(dt) if len(tr.t) > 1 else tr for tr in tracks]
    return tracks


def speed_consistency(tracks: list[ObstacleTrack], *, moving: float = 1.0) -> float:
    """Median ratio of the recorded speed to the speed implied by consecutive positions (moving states).

    1.0 for consistent files; some converted recordings state a time step that
    does not match their positions (e.g. a ratio of 0.5), which corrupts both
    the velocity features and the constant-velocity baseline.
    """
    ratios = []
    for tr in tracks:
        if len(tr.t) < 3:
            continue
        v_pos = _position_speed(tr)
        ok = v_pos > moving
        ratios.append(tr.v[ok] / v_pos[ok])
    return float(np.median(np.concatenate(ratios))) if ratios and sum(map(len, ratios)) else 1.0


def _position_speed(track: ObstacleTrack) -> np.ndarray:
    """Speed ``[T]`` (m/s) that ``track``'s positions drive (central differences)."""
    return np.hypot(np.gradient(track.x, track.t), np.gradient(track.y, track.t))


def derived_speed(track: ObstacleTrack) -> ObstacleTrack:
    """``track`` with speed (and acceleration) from its positions (central differences)."""
    if len(track.t) < 2:
        return track
    v = _position_speed(track)
    return replace(track, v=v, a=np.gradient(v, track.t))


#: a file whose ``speed_consistency`` is off 1 by more than this states speeds its positions do not drive
SPEED_TOLERANCE = 0.25


def speeds_disagree(ratio: float, tolerance: float = SPEED_TOLERANCE) -> bool:
    """Whether a file's ``speed_consistency`` ``ratio`` says its recorded speeds are not its positions' (off 1
    by more than ``tolerance``): then its speeds are to be derived from positions (``derived_speed``)."""
    return abs(ratio - 1.0) > tolerance


@dataclass(frozen=True, eq=False)
class ObstacleHistory:
    """Past states of M obstacles on a common grid ending at the current time.

    Attributes:
        ids: ``[M]`` obstacle ids. t: ``[H]`` time, s (last = now).
        xy: ``[M,H,2]`` m. yaw, v: ``[M,H]``. valid: ``[M,H]`` bool (False where unobserved).
        length, width: ``[M]`` m.
    """

    ids: np.ndarray
    t: np.ndarray
    xy: np.ndarray
    yaw: np.ndarray
    v: np.ndarray
    valid: np.ndarray
    length: np.ndarray
    width: np.ndarray


def histories(tracks: list[ObstacleTrack], now: float, *, duration: float = 2.0, dt: float = 0.1) -> ObstacleHistory:
    """The past ``duration`` seconds (inclusive of ``now``) of every track, at step ``dt``.

    Only states at or before ``now`` are used; tracks not observed at ``now``
    are kept with ``valid`` False at the missing steps.
    """
    h = int(round(duration / dt)) + 1
    t = now - dt * np.arange(h)[::-1]
    m = len(tracks)
    xy = np.zeros((m, h, 2))
    yaw, v = np.zeros((m, h)), np.zeros((m, h))
    valid = np.zeros((m, h), dtype=bool)
    for i, tr in enumerate(tracks):
        ok = (t >= tr.t[0] - 1e-9) & (t <= tr.t[-1] + 1e-9)
        valid[i] = ok
        if ok.any():
            xy[i, ok, 0] = np.interp(t[ok], tr.t, tr.x)
            xy[i, ok, 1] = np.interp(t[ok], tr.t, tr.y)
            yaw[i, ok] = np.interp(t[ok], tr.t, tr.yaw)
            v[i, ok] = np.interp(t[ok], tr.t, tr.v)
    return ObstacleHistory(ids=np.array([tr.obstacle_id for tr in tracks], dtype=np.int64), t=t, xy=xy, yaw=yaw,
                           v=v, valid=valid, length=np.array([tr.length for tr in tracks]),
                           width=np.array([tr.width for tr in tracks]))
