"""Simulated Oculus Quest 1 head orientation of the VR experiment, and its CSV writer.

The Quest 1 has no eye tracker, so the paper's participants turned their heads
to look and kept their eyes straight ahead (section 6). A look at a person
therefore points the head's yaw at that person's angle, with a per-look error
and the participant's yaw-zero offset; head turns follow a minimum-jerk profile
lasting 150 ms + 3.5 ms per degree; while a person moves the head follows.
Looks at nothing turn the head at least 30 degrees away from everyone present.

The headset logs at about 72 Hz with jittered intervals, dropped single samples
and occasional longer gaps, as Unity's per-frame logging does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from study.ingest import HEADSET_COLUMNS
from study.participants.attention import NOTHING, Looks
from study.participants.config import VRSimulationConfig
from study.schedule.targets import TargetTracks

_GRID_MS = 5.0  # the head trajectory is built on a 200 Hz grid and sampled at the headset's times


def _minimum_jerk(p: np.ndarray) -> np.ndarray:
    return p**3 * (10 - 15 * p + 6 * p**2)


def _away_from_people(angles: np.ndarray, rng: np.random.Generator) -> float:
    for _ in range(200):
        yaw = rng.uniform(-110.0, 110.0)
        if angles.size == 0 or np.min(np.abs((angles - yaw + 180.0) % 360.0 - 180.0)) >= 30.0:
            return yaw
    return 150.0  # everyone is in front: look behind


def simulate_head_recording(
    looks: Looks,
    tracks: TargetTracks,
    rate_hz: float,
    config: VRSimulationConfig,
    rng: np.random.Generator,
) -> pd.DataFrame:
    """Turn a look sequence into irregular ~72 Hz head-orientation samples.

    Parameters
    ----------
    looks : Looks
        In stimulus time (ms from the first time step).
    tracks : TargetTracks
        The schedule's angles and distances per time step.
    rate_hz : float
        The schedule's time steps per second (25 in the paper: 0.04 s).
    config : VRSimulationConfig
    rng : numpy.random.Generator

    Returns
    -------
    DataFrame
        :data:`HEADSET_COLUMNS`; yaw wrapped to [-180, 180), positive to the
        right, in the schedule's angle convention.
    """
    n_steps = tracks.n_frames
    step_ms = 1000.0 / rate_hz
    lead_in = config.lead_in_s * 1000.0
    end_ms = n_steps * step_ms + config.lead_out_s * 1000.0
    grid = np.arange(-lead_in, end_ms + _GRID_MS, _GRID_MS)
    step = np.clip((grid // step_ms).astype(np.int64), 0, n_steps - 1)
    seg = np.clip(np.searchsorted(looks.start_ms, grid, side="right") - 1, 0, len(looks) - 1)

    # The generator is drawn from in a fixed order (yaw, pitch and roll, sample times,
    # noise): the same seed gives the same file.
    yaw, on_person = _head_yaw(looks, tracks, grid, step, seg, step_ms, config, rng)
    # People nearer than the eye line make the head tilt down a little; roll is small.
    target = looks.target[seg]
    distance = np.where(on_person, tracks.distance_m[step, np.where(on_person, target, 0)], 3.0)
    pitch_base = rng.normal(-2.0, 2.0)
    pitch = pitch_base - np.degrees(np.arctan2(0.15, np.maximum(distance, 0.5)))
    roll = np.full(len(grid), rng.normal(0.0, 1.5))
    times = _sample_times(-lead_in, end_ms, config, rng)

    noise = config.head_noise_deg
    yaw_s = np.interp(times, grid, yaw) + rng.normal(0.0, noise, len(times))
    pitch_s = np.interp(times, grid, pitch) + rng.normal(0.0, noise, len(times))
    roll_s = np.interp(times, grid, roll) + rng.normal(0.0, noise / 2, len(times))
    return pd.DataFrame(
        {
            "time_s": times / 1000.0,
            "yaw_deg": (yaw_s + 180.0) % 360.0 - 180.0,
            "pitch_deg": pitch_s,
            "roll_deg": roll_s,
        }
    )


def _head_yaw(
    looks: Looks,
    tracks: TargetTracks,
    grid: np.ndarray,
    step: np.ndarray,
    seg: np.ndarray,
    step_ms: float,
    config: VRSimulationConfig,
    rng: np.random.Generator,
) -> tuple[np.ndarray, np.ndarray]:
    """Head yaw on the time grid, and whether each grid point looks at a person.

    Each look aims at its person's angle plus a look error, or away from
    everyone; the head turns there on a minimum-jerk path from where it is when
    the look starts (which may be mid-turn, if the previous look was short).
    The headset's yaw zero is off by one offset per participant.
    """
    n_steps = tracks.n_frames
    seg_start = looks.start_ms
    target = looks.target[seg]
    n_seg = len(looks)
    error = rng.normal(0.0, config.look_error_sd_deg, n_seg)
    yaw_zero = rng.normal(0.0, config.yaw_offset_sd_deg)
    fixed = np.zeros(n_seg)
    for away in np.nonzero(looks.target == NOTHING)[0]:
        s = int(np.clip(seg_start[away] // step_ms, 0, n_steps - 1))
        fixed[away] = _away_from_people(tracks.angle_deg[s][tracks.present[s]], rng)
    on_person = target != NOTHING
    goal = fixed[seg].copy()
    goal[on_person] = tracks.angle_deg[step[on_person], target[on_person]] + error[seg[on_person]]

    bounds = np.searchsorted(seg, np.arange(n_seg + 1))
    yaw = goal.copy()
    for i in range(1, n_seg):
        a, b = bounds[i], bounds[i + 1]
        if a == b or a == 0:
            continue
        start_yaw = yaw[a - 1]
        duration = 150.0 + 3.5 * abs(goal[a] - start_yaw)
        local = grid[a:b] - seg_start[i]
        turning = local < duration
        p = np.clip(local[turning] / duration, 0.0, 1.0)
        yaw[a:b][turning] = start_yaw + (goal[a:b][turning] - start_yaw) * _minimum_jerk(p)
    return yaw + yaw_zero, on_person


def _sample_times(start_ms: float, end_ms: float, config: VRSimulationConfig, rng: np.random.Generator) -> np.ndarray:
    """Headset sample times (ms): ~72 Hz with jitter, single drops and longer gaps; first and last kept."""
    period = 1000.0 / config.rate_hz
    span = end_ms - start_ms
    n_max = int(span / period * 1.2) + 10
    intervals = np.clip(rng.normal(period, config.jitter_ms, n_max), 0.3 * period, None)
    times = start_ms + np.concatenate([[0.0], np.cumsum(intervals)])
    times = times[times <= end_ms]
    keep = rng.random(len(times)) >= config.drop_share
    keep[0] = keep[-1] = True
    n_gaps = rng.poisson(config.gaps.per_min * span / 60000.0)
    for g0 in rng.uniform(start_ms, end_ms, n_gaps):
        length = float(np.clip(rng.lognormal(np.log(config.gaps.median_ms), 0.5), 60.0, 2000.0))
        keep &= ~((times > g0) & (times < g0 + length))
    keep[0] = keep[-1] = True
    return times[keep]


def write_headset_csv(path: Path, samples: pd.DataFrame) -> int:
    """Write head-orientation samples as the Quest CSV: ``time_s,yaw_deg,pitch_deg,roll_deg``.

    The columns are :data:`study.ingest.HEADSET_COLUMNS`, the Euler form that
    :func:`study.ingest.read_headset` reads; time counts from the start of the
    animation.

    Times with 4 decimals (0.1 ms), angles with 3 (a Unity logger's float
    precision is finer, but nothing downstream needs it).

    Returns
    -------
    int
        Number of samples written.
    """
    # One format per column: times to 0.1 ms, angles to 0.001 deg.
    body = pd.DataFrame(
        {
            "time_s": samples["time_s"].map("{:.4f}".format),
            **{c: samples[c].map("{:.3f}".format) for c in HEADSET_COLUMNS[1:]},
        }
    )
    body.to_csv(path, index=False, lineterminator="\n")
    return len(body)
