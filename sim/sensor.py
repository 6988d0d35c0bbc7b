"""A simulated surveillance sensor for trials: truth in, ``Track``s out (ENU m about an Origin, ns).

The model is pure and seeded (:func:`observe`: randomness only through the ``numpy.random.
Generator`` passed in, time passed in as integer nanoseconds); :class:`SimulatedSensor` adds the
two pieces of state a real sensor has, the latency pipeline and its track numbering, and builds
the :class:`~swarm_ca.io.messages.TrackReport` of each scan with the caller's ``Encoder``. There
is no I/O here: the process that owns the targets' truth calls it and publishes the bytes.

Rules
-----
1. Frames: truth, the sensor's mount and every intermediate are ENU metres (m/s) about the trial's
   :class:`~swarm_ca.io.world.Origin`; tracks leave in WGS-84 degrees / metres above MSL / NED m/s
   through ``Origin.to_geodetic`` (the world layer's convention, no hand-written degree constants).
2. What is detected: a truth target is *visible* when its true slant range from the sensor is at
   most ``range_m`` and its true line of sight lies within the field of view. The field of view is
   measured in the boresight frame (the ENU frame turned by the boresight azimuth, then tilted by
   its elevation): off-boresight azimuth ``|atan2(right, forward)| <= fov_az_half_deg`` and
   elevation ``|atan2(up, horizontal)| <= fov_el_half_deg``; 180 / 90 see everything. A mounted
   sensor's boresight is its platform's velocity direction; a ground sensor's is fixed. Each
   visible target is detected with probability ``p_detect``, independently per scan; invisible
   targets are never reported. The sensor does not see itself: the caller leaves its platform
   out of the targets.
3. Noise: a detection's position and velocity are truth plus independent zero-mean Gaussian
   errors, per ENU axis: east and north with ``pos_sigma_h_m`` / ``vel_sigma_h_mps``, up with
   ``pos_sigma_v_m`` / ``vel_sigma_v_mps``. Those sigmas are reported as the track's uncertainty,
   so the horizontal sigma is a per-axis standard deviation (a circular error), the meaning the
   world layer's rule 3 widens the protected volume with.
4. Clutter: each scan adds a Poisson number (mean ``false_tracks_per_scan``) of false tracks,
   uniform in volume inside the range and field of view, with velocities drawn per axis from
   N(0, ``CLUTTER_SPEED_SIGMA_MPS``^2) and the sensor's sigmas as uncertainty.
5. Time: a scan at ``t_ns`` measures the truth given for ``t_ns``; every track of it has
   ``t_valid_ns = t_ns`` and the scan's report has ``stamp_ns = t_ns`` (the time of validity of
   its content). The report is released exactly ``latency_s`` later (rounded to the ns): ``poll``
   at ``now_ns`` returns every report with ``t_ns + latency <= now_ns`` and none other, oldest
   first. Scans come at most ``scan_rate_hz`` times a second: the next one ``1 / scan_rate_hz``
   after the previous one or later. Every scan yields a report, an empty one when nothing was
   detected (a report is *all* tracks of a scan, so a missed detection removes the track
   downstream).
6. Ids: a truth target keeps one ``track_id`` for the whole trial. :class:`SimulatedSensor`
   numbers them 1, 2, ... in the order it first detects targets, as a tracker numbers its
   tracks (the pure :func:`observe` uses a numbering it is given, by default the truth id);
   every false track is a new track with an id from ``CLUTTER_FIRST_TRACK_ID`` on. ``source``
   is ``"sim"``; ``vehicle_id_hint`` is None unless the target's truth id is listed as
   cooperative, in which case the hint is that id (a fleet aircraft the sensor identifies, to
   exercise the world layer's duplicate suppression, its rule 4).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import Final

import msgspec
import numpy as np
from numpy.typing import ArrayLike, NDArray

from swarm_ca.io.keys import MAX_ENTITY_ID
from swarm_ca.io.messages import (
    MAX_POS_SIGMA_M,
    MAX_VEL_SIGMA_MPS,
    Encoder,
    Track,
    TrackReport,
)
from swarm_ca.io.world import Origin

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
BoolArray = NDArray[np.bool_]

SOURCE: Final = "sim"
CLUTTER_SPEED_SIGMA_MPS: Final = 5.0
"""Per-axis standard deviation of a false track's velocity (rule 4)."""
CLUTTER_FIRST_TRACK_ID: Final = 2**31
"""False tracks are numbered from here; truth targets below it (rule 6)."""


# ----------------------------------------------------------------------------------- parameters
@dataclass(frozen=True, slots=True)
class SensorParams:
    """Performance of a simulated sensor (rules 2-5).

    Attributes
    ----------
    range_m : float
        Maximum slant range of detection, m, ``> 0``.
    fov_az_half_deg : float
        Field-of-view half-angle in azimuth about the boresight, deg, in ``(0, 180]``
        (180: all round).
    fov_el_half_deg : float
        Field-of-view half-angle in elevation about the boresight, deg, in ``(0, 90]``
        (90 with an azimuth of 180: omnidirectional).
    pos_sigma_h_m, pos_sigma_v_m : float
        1-sigma position error per horizontal axis (east, north) and vertically, m, ``>= 0``.
    vel_sigma_h_mps, vel_sigma_v_mps : float
        1-sigma velocity error per horizontal axis and vertically, m/s, ``>= 0``.
    p_detect : float
        Probability of detecting a visible target in one scan, in ``[0, 1]``.
    latency_s : float
        Time from a measurement to the release of its report, s, ``>= 0``.
    scan_rate_hz : float
        Maximum scan rate, Hz, ``> 0``.
    false_tracks_per_scan : float
        Mean of the Poisson number of false tracks per scan, ``>= 0``.
    coast_s : float
        How long the tracker keeps reporting a target it missed, with its last measurement
        (rule 7), s, ``>= 0``.
    """

    range_m: float
    fov_az_half_deg: float
    fov_el_half_deg: float
    pos_sigma_h_m: float
    pos_sigma_v_m: float
    vel_sigma_h_mps: float
    vel_sigma_v_mps: float
    p_detect: float
    latency_s: float
    scan_rate_hz: float
    false_tracks_per_scan: float = 0.0
    coast_s: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            number = isinstance(value, int | float) and not isinstance(value, bool)
            if not (number and math.isfinite(value)):
                raise ValueError(f"sensor {f.name} must be a finite number, got {value!r}")
        _check_range("range_m", self.range_m, low=0.0, high=math.inf, low_open=True)
        _check_range("fov_az_half_deg", self.fov_az_half_deg, low=0.0, high=180.0, low_open=True)
        _check_range("fov_el_half_deg", self.fov_el_half_deg, low=0.0, high=90.0, low_open=True)
        # The sigmas travel in every Track, so they must pass the message's limits.
        for name in ("pos_sigma_h_m", "pos_sigma_v_m"):
            _check_range(name, getattr(self, name), low=0.0, high=MAX_POS_SIGMA_M)
        for name in ("vel_sigma_h_mps", "vel_sigma_v_mps"):
            _check_range(name, getattr(self, name), low=0.0, high=MAX_VEL_SIGMA_MPS)
        _check_range("p_detect", self.p_detect, low=0.0, high=1.0)
        _check_range("latency_s", self.latency_s, low=0.0, high=math.inf)
        _check_range("scan_rate_hz", self.scan_rate_hz, low=0.0, high=math.inf, low_open=True)
        _check_range("false_tracks_per_scan", self.false_tracks_per_scan, low=0.0, high=math.inf)
        _check_range("coast_s", self.coast_s, low=0.0, high=math.inf)

    @property
    def scan_period_ns(self) -> int:
        """Shortest time between two scans, ns."""
        return round(1e9 / self.scan_rate_hz)

    @property
    def latency_ns(self) -> int:
        """Measurement-to-release latency, ns (rule 5)."""
        return round(self.latency_s * 1e9)


def _check_range(
    name: str, value: float, *, low: float, high: float, low_open: bool = False
) -> None:
    below = value <= low if low_open else value < low
    if below or value > high:
        bracket = "(" if low_open else "["
        raise ValueError(f"sensor {name} must be in {bracket}{low}, {high}], got {value!r}")


IDEAL: Final = SensorParams(
    range_m=10_000.0,
    fov_az_half_deg=180.0,
    fov_el_half_deg=90.0,
    pos_sigma_h_m=0.0,
    pos_sigma_v_m=0.0,
    vel_sigma_h_mps=0.0,
    vel_sigma_v_mps=0.0,
    p_detect=1.0,
    latency_s=0.0,
    scan_rate_hz=10.0,
)
"""A perfect sensor: omnidirectional to 10 km (beyond any encounter's pruning radius), no noise,
every scan detects, no latency, no clutter, one scan per 10 Hz decision tick. Its tracks are the
truth to the precision of the geodesy round trip."""

REALISTIC: Final = SensorParams(
    range_m=1_000.0,
    fov_az_half_deg=60.0,
    fov_el_half_deg=40.0,
    pos_sigma_h_m=5.0,
    pos_sigma_v_m=8.0,
    vel_sigma_h_mps=1.0,
    vel_sigma_v_mps=1.0,
    p_detect=0.9,
    latency_s=0.3,
    scan_rate_hz=4.0,
    false_tracks_per_scan=0.05,
    coast_s=2.0,
)
"""A small electronically scanned detect-and-avoid radar, of the panel class flown on small UAS,
against a small-UAS-sized target. Representative values of that class, not one datasheet:

- a 120 x 80 deg panel (half-angles 60 / 40 deg); about 1 km detection range against a
  small-UAS-sized target (such radars are quoted at 2 km and more against light aircraft);
- position 5 m per horizontal axis: about 0.5 deg of azimuth accuracy at 500 m (4.4 m) plus a
  metre of range error; 8 m vertically: elevation is measured worse, about 1 deg (8.7 m at 500 m);
- velocity 1 m/s per axis: what a track filter gives after a few scans at this rate;
- detection probability 0.9 per scan, 4 Hz track-while-scan updates;
- 0.3 s from measurement to publication (tracker, sensor bridge, network);
- 0.05 false tracks per scan (one every 5 s), uniform in the field of view;
- the tracker coasts a missed target for 2 s (a missed detection at Pd 0.9 or a target briefly
  outside the panel while the own-ship turns away does not drop the track).

An EO/IR camera has better angles and much worse range (an elongated error the per-axis model of
rule 3 does not represent); use a large ``pos_sigma_h_m`` to model one conservatively.
"""

PRESETS: Final[Mapping[str, SensorParams]] = {"ideal": IDEAL, "realistic": REALISTIC}


def preset(name: str) -> SensorParams:
    """The named preset (:data:`PRESETS`); ValueError for an unknown name."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(
            f"unknown sensor preset {name!r}; known: {', '.join(sorted(PRESETS))}"
        ) from None


# ----------------------------------------------------------------------------------- mounting
@dataclass(frozen=True, slots=True)
class Mount:
    """Where the sensor is and where it looks, at one scan (ENU about the trial's origin).

    Build with :meth:`ground` or :meth:`on_platform`.

    Attributes
    ----------
    pos_enu_m : tuple of 3 float
        Sensor position, ENU, m.
    boresight_az_deg : float
        Boresight azimuth, true bearing clockwise from north, deg.
    boresight_el_deg : float
        Boresight elevation above the horizontal, deg, in ``[-90, 90]``.
    """

    pos_enu_m: tuple[float, float, float]
    boresight_az_deg: float
    boresight_el_deg: float = 0.0

    def __post_init__(self) -> None:
        values = (*self.pos_enu_m, self.boresight_az_deg, self.boresight_el_deg)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"mount must be finite, got {self}")
        if not -90.0 <= self.boresight_el_deg <= 90.0:
            raise ValueError(f"boresight_el_deg must be in [-90, 90], got {self.boresight_el_deg}")

    @staticmethod
    def ground(
        pos_enu_m: ArrayLike, *, boresight_az_deg: float, boresight_el_deg: float = 0.0
    ) -> Mount:
        """A sensor fixed on the ground (or a mast) looking along a fixed boresight."""
        p = np.asarray(pos_enu_m, dtype=np.float64).reshape(3)
        return Mount((float(p[0]), float(p[1]), float(p[2])), boresight_az_deg, boresight_el_deg)

    @staticmethod
    def on_platform(pos_enu_m: ArrayLike, vel_enu_mps: ArrayLike) -> Mount:
        """A sensor on an aircraft, looking along its velocity (rule 2).

        Raises
        ------
        ValueError
            When the velocity is zero: the boresight is then undefined.
        """
        p = np.asarray(pos_enu_m, dtype=np.float64).reshape(3)
        v = np.asarray(vel_enu_mps, dtype=np.float64).reshape(3)
        horizontal = math.hypot(v[0], v[1])
        if not (math.isfinite(horizontal) and math.hypot(horizontal, v[2]) > 0.0):
            raise ValueError(f"a platform's boresight needs a non-zero velocity, got {v}")
        return Mount(
            (float(p[0]), float(p[1]), float(p[2])),
            math.degrees(math.atan2(v[0], v[1])),
            math.degrees(math.atan2(v[2], horizontal)),
        )

    def boresight_from_enu(self) -> FloatArray:
        """Rotation (3, 3) taking ENU vectors to the boresight frame (forward, right, up)."""
        az = math.radians(self.boresight_az_deg)
        el = math.radians(self.boresight_el_deg)
        forward_h = np.array([math.sin(az), math.cos(az), 0.0])
        right = np.array([math.cos(az), -math.sin(az), 0.0])
        up = np.array([0.0, 0.0, 1.0])
        # Tilt about the right axis by the elevation.
        forward = math.cos(el) * forward_h + math.sin(el) * up
        tilted_up = -math.sin(el) * forward_h + math.cos(el) * up
        return np.stack((forward, right, tilted_up))


def in_view(params: SensorParams, mount: Mount, pos_enu_m: FloatArray) -> BoolArray:
    """Whether each position lies within the sensor's range and field of view (rule 2).

    Parameters
    ----------
    params : SensorParams
    mount : Mount
    pos_enu_m : ndarray of float, shape (n, 3)
        Positions, ENU, m.

    Returns
    -------
    ndarray of bool, shape (n,)
    """
    los = np.asarray(pos_enu_m, dtype=np.float64).reshape(-1, 3) - np.array(mount.pos_enu_m)
    b = los @ mount.boresight_from_enu().T
    az = np.degrees(np.arctan2(b[:, 1], b[:, 0]))
    el = np.degrees(np.arctan2(b[:, 2], np.hypot(b[:, 0], b[:, 1])))
    within = (np.abs(az) <= params.fov_az_half_deg) & (np.abs(el) <= params.fov_el_half_deg)
    close = np.linalg.norm(los, axis=1) <= params.range_m
    return np.asarray(within & close, dtype=np.bool_)


# ----------------------------------------------------------------------------------- the model
@dataclass(frozen=True, slots=True)
class Observation:
    """The detections of one scan, as tracks and as the ENU arrays they were built from.

    Attributes
    ----------
    t_valid_ns : int
        Measurement time, UTC ns (rule 5).
    tracks : tuple of Track
        One per detection: truth detections first (in target order), then false tracks.
    target_ids : ndarray of int, shape (n,)
        Truth id behind each track, 0 for a false track.
    pos_enu_m : ndarray of float, shape (n, 3)
        Measured positions, ENU, m.
    vel_enu_mps : ndarray of float, shape (n, 3)
        Measured velocities, ENU, m/s.
    """

    t_valid_ns: int
    tracks: tuple[Track, ...]
    target_ids: IntArray
    pos_enu_m: FloatArray
    vel_enu_mps: FloatArray
    coasted: tuple[Track, ...] = ()
    """Tracks of missed targets the tracker still reports (rule 7), after ``tracks``."""

    @property
    def false_tracks(self) -> int:
        """How many of the tracks are clutter."""
        return int(np.count_nonzero(self.target_ids == 0))


def observe(
    params: SensorParams,
    *,
    mount: Mount,
    t_ns: int,
    target_ids: ArrayLike,
    pos_enu_m: ArrayLike,
    vel_enu_mps: ArrayLike,
    origin: Origin,
    rng: np.random.Generator,
    track_ids: Mapping[int, int] | None = None,
    cooperative_ids: Collection[int] = (),
    clutter_first_id: int = CLUTTER_FIRST_TRACK_ID,
) -> Observation:
    """One scan of the truth at ``t_ns``: detections with noise, and clutter (rules 1-6).

    Parameters
    ----------
    params : SensorParams
    mount : Mount
        The sensor's position and boresight at ``t_ns``.
    t_ns : int
        Measurement time, UTC ns, ``> 0``.
    target_ids : array_like of int, shape (n,)
        Truth ids, unique, in ``1 .. CLUTTER_FIRST_TRACK_ID - 1``.
    pos_enu_m : array_like of float, shape (n, 3)
        True positions at ``t_ns``, ENU, m.
    vel_enu_mps : array_like of float, shape (n, 3)
        True velocities at ``t_ns``, ENU, m/s.
    origin : Origin
        The trial's ENU origin.
    rng : numpy.random.Generator
        The only source of randomness.
    track_ids : mapping of truth id to track id, optional
        The tracker's numbering (rule 6); by default a target's track id is its truth id.
    cooperative_ids : collection of int
        Truth ids that are fleet vehicle ids; their tracks carry ``vehicle_id_hint``.
    clutter_first_id : int
        Track id of the scan's first false track; the others follow it.

    Returns
    -------
    Observation

    Raises
    ------
    ValueError
        On shapes that do not match, non-finite truth, or ids out of range.
    """
    ids, det_pos, det_vel = _measure(
        params,
        mount=mount,
        t_ns=t_ns,
        target_ids=target_ids,
        pos_enu_m=pos_enu_m,
        vel_enu_mps=vel_enu_mps,
        rng=rng,
    )
    numbering = {} if track_ids is None else track_ids
    tracks = _tracks(
        params,
        origin=origin,
        t_ns=t_ns,
        pos=det_pos,
        vel=det_vel,
        track_ids=_track_ids(ids, numbering, clutter_first_id),
        hints=[int(i) if int(i) in cooperative_ids else None for i in ids.tolist()],
    )
    return Observation(t_ns, tracks, ids, det_pos, det_vel)


def _measure(
    params: SensorParams,
    *,
    mount: Mount,
    t_ns: int,
    target_ids: ArrayLike,
    pos_enu_m: ArrayLike,
    vel_enu_mps: ArrayLike,
    rng: np.random.Generator,
) -> tuple[IntArray, FloatArray, FloatArray]:
    """Truth ids (0: clutter), measured positions and velocities of one scan (rules 2-4)."""
    ids = np.asarray(target_ids, dtype=np.int64).reshape(-1)
    n = ids.shape[0]
    pos = np.asarray(pos_enu_m, dtype=np.float64).reshape(n, 3)
    vel = np.asarray(vel_enu_mps, dtype=np.float64).reshape(n, 3)
    if t_ns <= 0:
        raise ValueError(f"t_ns must be > 0, got {t_ns}")
    if n and (ids.min() < 1 or ids.max() >= CLUTTER_FIRST_TRACK_ID):
        raise ValueError(f"target ids must be in 1..{CLUTTER_FIRST_TRACK_ID - 1}")
    if np.unique(ids).shape[0] != n:
        raise ValueError("target ids must be unique")
    if not (np.all(np.isfinite(pos)) and np.all(np.isfinite(vel))):
        raise ValueError("target positions and velocities must be finite")
    # Every draw is made for every target, visible or not, so that one target's randomness does
    # not depend on where the others are.
    sigma_pos = np.array([params.pos_sigma_h_m, params.pos_sigma_h_m, params.pos_sigma_v_m])
    sigma_vel = np.array([params.vel_sigma_h_mps, params.vel_sigma_h_mps, params.vel_sigma_v_mps])
    detected = rng.random(n) < params.p_detect
    pos_err = rng.standard_normal((n, 3)) * sigma_pos
    vel_err = rng.standard_normal((n, 3)) * sigma_vel
    hit = detected & in_view(params, mount, pos)
    n_false = int(rng.poisson(params.false_tracks_per_scan))
    false_pos = _uniform_in_view(params, mount, n_false, rng)
    false_vel = rng.standard_normal((n_false, 3)) * CLUTTER_SPEED_SIGMA_MPS
    return (
        np.concatenate((ids[hit], np.zeros(n_false, dtype=np.int64))),
        np.concatenate((pos[hit] + pos_err[hit], false_pos)),
        np.concatenate((vel[hit] + vel_err[hit], false_vel)),
    )


def _track_ids(
    target_ids: IntArray, numbering: Mapping[int, int], clutter_first_id: int
) -> list[int]:
    """Track id of each detection: the numbering's (default the truth id), or a clutter id."""
    out: list[int] = []
    n_false = 0
    for i in target_ids.tolist():
        if i > 0:
            out.append(numbering.get(i, i))
        else:
            out.append(_clutter_id(clutter_first_id + n_false))
            n_false += 1
    return out


def _clutter_id(raw: int) -> int:
    """False-track ids cycle through ``CLUTTER_FIRST_TRACK_ID .. MAX_ENTITY_ID``."""
    span = MAX_ENTITY_ID - CLUTTER_FIRST_TRACK_ID + 1
    return CLUTTER_FIRST_TRACK_ID + (raw - CLUTTER_FIRST_TRACK_ID) % span


def _uniform_in_view(
    params: SensorParams, mount: Mount, n: int, rng: np.random.Generator
) -> FloatArray:
    """``n`` positions uniform in volume inside the range and field of view (rule 4), ENU m."""
    r = params.range_m * np.cbrt(rng.random(n))
    az = np.radians(rng.uniform(-params.fov_az_half_deg, params.fov_az_half_deg, n))
    # Uniform in volume: the sine of the elevation is uniform.
    el_half = math.radians(params.fov_el_half_deg)
    el = np.arcsin(rng.uniform(-math.sin(el_half), math.sin(el_half), n))
    b = np.column_stack((r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)))
    return np.asarray(b @ mount.boresight_from_enu() + np.array(mount.pos_enu_m), dtype=np.float64)


def _tracks(
    params: SensorParams,
    *,
    origin: Origin,
    t_ns: int,
    pos: FloatArray,
    vel: FloatArray,
    track_ids: Sequence[int],
    hints: Sequence[int | None],
) -> tuple[Track, ...]:
    if not track_ids:
        return ()
    lat, lon, alt = origin.to_geodetic(pos)
    return tuple(
        Track(
            track_id=track_ids[k],
            lat_deg=float(lat[k]),
            lon_deg=float(lon[k]),
            alt_msl_m=float(alt[k]),
            vel_ned_mps=(float(vel[k, 1]), float(vel[k, 0]), float(-vel[k, 2])),
            pos_sigma_h_m=params.pos_sigma_h_m,
            pos_sigma_v_m=params.pos_sigma_v_m,
            vel_sigma_h_mps=params.vel_sigma_h_mps,
            vel_sigma_v_mps=params.vel_sigma_v_mps,
            t_valid_ns=t_ns,
            source=SOURCE,
            vehicle_id_hint=hints[k],
        )
        for k in range(len(track_ids))
    )


# ----------------------------------------------------------------------------------- the sensor
@dataclass(frozen=True, slots=True)
class Release:
    """A scan's report, due for publication: the stamped Struct and its msgpack bytes."""

    report: TrackReport
    payload: bytes


class SimulatedSensor:
    """A sensor with a latency pipeline and a tracker's numbering (rules 5 and 6).

    Parameters
    ----------
    params : SensorParams
    encoder : Encoder
        Stamps the reports; its ``sender_id`` is the sensor id.
    origin : Origin
        The trial's ENU origin.
    rng : numpy.random.Generator
        The only source of randomness.
    start_ns : int
        Earliest time of the first scan, UTC ns.
    mount : Mount, optional
        A fixed mount (a ground sensor); a sensor on a platform gives its mount to every scan.
    cooperative_ids : collection of int
        Truth ids that are fleet vehicle ids (their tracks carry ``vehicle_id_hint``).

    Examples
    --------
    The owner of the truth drives it from its own loop::

        while sensor.next_scan_ns <= now_ns:
            t = sensor.next_scan_ns
            sensor.scan(t, target_ids=ids, pos_enu_m=pos_at(t), vel_enu_mps=vel_at(t))
        for release in sensor.poll(now_ns):
            bus.publish(release.payload, category=Category.TRACK, entity_id=sensor.sensor_id)
    """

    def __init__(
        self,
        params: SensorParams,
        *,
        encoder: Encoder,
        origin: Origin,
        rng: np.random.Generator,
        start_ns: int,
        mount: Mount | None = None,
        cooperative_ids: Collection[int] = (),
    ) -> None:
        if start_ns <= 0:
            raise ValueError(f"start_ns must be > 0, got {start_ns}")
        self.params = params
        self.origin = origin
        self.mount = mount
        self.cooperative_ids = frozenset(int(i) for i in cooperative_ids)
        self._encoder = encoder
        self._rng = rng
        self._next_scan_ns = start_ns
        self._track_ids: dict[int, int] = {}
        self._next_clutter_id = CLUTTER_FIRST_TRACK_ID
        self._pending: deque[tuple[int, Observation]] = deque()
        self._last: dict[int, tuple[int, Track]] = {}

    @property
    def sensor_id(self) -> int:
        """The sensor's id (the encoder's ``sender_id``)."""
        return self._encoder.sender_id

    @property
    def next_scan_ns(self) -> int:
        """The earliest time of the next scan, UTC ns."""
        return self._next_scan_ns

    @property
    def pending(self) -> int:
        """Scans measured but not yet released."""
        return len(self._pending)

    @property
    def track_ids(self) -> Mapping[int, int]:
        """Truth id -> track id of every target detected so far (rule 6)."""
        return dict(self._track_ids)

    def scan(
        self,
        t_ns: int,
        *,
        target_ids: ArrayLike,
        pos_enu_m: ArrayLike,
        vel_enu_mps: ArrayLike,
        mount: Mount | None = None,
    ) -> Observation:
        """Measure the truth at ``t_ns`` and schedule its report for ``t_ns + latency``.

        Parameters
        ----------
        t_ns : int
            Measurement time, UTC ns, at or after :attr:`next_scan_ns`.
        target_ids, pos_enu_m, vel_enu_mps
            Truth at ``t_ns``, as in :func:`observe`.
        mount : Mount, optional
            This scan's mount; required when the sensor has no fixed one.

        Returns
        -------
        Observation
            What the report will carry (for the caller's records and tests).
        """
        if t_ns < self._next_scan_ns:
            raise ValueError(
                f"scan at {t_ns} ns is before the next possible scan at {self._next_scan_ns} ns "
                f"({self.params.scan_rate_hz} Hz)"
            )
        where = mount if mount is not None else self.mount
        if where is None:
            raise ValueError("this sensor has no fixed mount: give each scan its mount")
        det_ids, det_pos, det_vel = _measure(
            self.params,
            mount=where,
            t_ns=t_ns,
            target_ids=target_ids,
            pos_enu_m=pos_enu_m,
            vel_enu_mps=vel_enu_mps,
            rng=self._rng,
        )
        # The tracker numbers a target when it first detects it.
        for i in det_ids[det_ids > 0].tolist():
            self._track_ids.setdefault(i, len(self._track_ids) + 1)
        tracks = _tracks(
            self.params,
            origin=self.origin,
            t_ns=t_ns,
            pos=det_pos,
            vel=det_vel,
            track_ids=_track_ids(det_ids, self._track_ids, self._next_clutter_id),
            hints=[i if i in self.cooperative_ids else None for i in det_ids.tolist()],
        )
        detected = det_ids.tolist()
        for i, track in zip(detected, tracks, strict=True):
            if i > 0:
                self._last[i] = (t_ns, track)
        coast_ns = round(self.params.coast_s * 1e9)
        coasted = tuple(
            track
            for i, (seen_ns, track) in sorted(self._last.items())
            if i not in detected and t_ns - seen_ns <= coast_ns
        )
        obs = Observation(t_ns, tracks, det_ids, det_pos, det_vel, coasted)
        self._next_clutter_id = _clutter_id(self._next_clutter_id + obs.false_tracks)
        self._next_scan_ns = t_ns + self.params.scan_period_ns
        self._pending.append((t_ns + self.params.latency_ns, obs))
        return obs

    def poll(self, now_ns: int) -> list[Release]:
        """The reports due at ``now_ns`` (released ``latency`` after their scan), oldest first."""
        out: list[Release] = []
        while self._pending and self._pending[0][0] <= now_ns:
            _, obs = self._pending.popleft()
            report = self._encoder.stamp(
                TrackReport(
                    sensor_id=self.sensor_id,
                    stamp_ns=obs.t_valid_ns,
                    tracks=obs.tracks + obs.coasted,
                )
            )
            out.append(Release(report, msgspec.msgpack.encode(report)))
        return out
