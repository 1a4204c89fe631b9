"""What a simulation will cost, estimated before anything is allocated, and the runs that
are refused because they cannot finish.

``duration_s: 1e9`` used to reach numpy as a 74.5 GiB allocation (a MemoryError
traceback), and ``duration_s: 1e6`` ran for hours without a word. Now:

- :func:`check_size` (called by :func:`formation.sim.scenario.parse`): the run's records
  must fit in the memory this machine has available, or the scenario is refused naming
  ``duration_s``.
- :func:`check_time` (called by ``formation simulate`` and ``compare`` before the run):
  a run estimated at more than :data:`MAX_RUN_S` is refused; one over :data:`NOTE_AFTER_S`
  gets a one-line note of its expected length on stderr.

The estimates are deliberately rough (within a factor of about 2): they only have to
tell a minute from a day.
"""

from __future__ import annotations

import sys

from formation.errors import UserError

#: [B] recorded per robot and control period by formation.sim.run: pose (3), twist (2),
#: command (2) and nearest distance (1) float64 per robot; leader, desired (2), measured
#: (2), errors (2) as 8-byte values and a 4-byte status per follower (7 x 8 + 4 per
#: follower, followers ~ robots).
RECORD_BYTES_PER_ROBOT_STEP = 8 * 8 + 7 * 8 + 4
#: Metrics, the CSV and the plots work on copies and slices of the records.
WORKING_COPIES = 3
#: [s] longest run accepted: a day. Longer ones are almost always a typo (1e6 for 1e2).
MAX_RUN_S = 24 * 3600.0
#: [s] runs expected to take longer than this say so first.
NOTE_AFTER_S = 60.0

#: [s] wall time per control period of the whole team (Python overhead, comms, metrics
#: and CSV), per follower and period for each controller family, and per robot and
#: physics substep. Measured with `formation simulate` on the shared 2-core development VM
#: (AMD EPYC, AVX2): 6000 periods of one follower in 4-9 s; grids of 20-250 followers
#: 65-90 us (dwa 160 us) per follower; substeps 1000 instead of 10 add 0.23 ms per robot.
STEP_S = 1.5e-3
FOLLOWER_STEP_S = {"paper": 8e-5, "refined": 8e-5, "desai": 7e-5, "dwa": 1.7e-4}
SUBSTEP_S = 2.5e-7
#: [s] per follower, camera and period with ``sensor: {model: vision}`` (render + detect;
#: the vision scenario's three cameras take about 0.4 s a period).
VISION_CAMERA_STEP_S = 0.13

def _available_bytes() -> int | None:
    """MemAvailable of /proc/meminfo [B], None where there is none."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    return None


def _gib(n: float) -> str:
    return f"{n / 2**30:.1f} GiB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 2 * 3600:
        return f"{s / 60:.0f} min"
    if s < 3 * 86400:
        return f"{s / 3600:.1f} h"
    return f"{s / 86400:.0f} days"


def record_bytes(duration: float, period: float, robots: int) -> float:
    """[B] memory for the records of a run, working copies included."""
    return duration / period * robots * RECORD_BYTES_PER_ROBOT_STEP * WORKING_COPIES


def check_size(duration: float, period: float, robots: int, file: str) -> None:
    """Refuses (UserError naming duration_s) a run whose records cannot fit in memory."""
    need = record_bytes(duration, period, robots)
    have = _available_bytes()
    if have is not None and need > have:
        steps = duration / period
        raise UserError(
            f"{file}: duration_s: {duration:g} s is {steps:.3g} control periods of {robots} robots: "
            f"about {_gib(need)} of records, and this machine has {_gib(have)} available; "
            f"shorten the run")


def estimate_seconds(sc, controller: str | None = None) -> float:
    """[s] rough wall time of one run of `sc` (with `controller` instead of its own)."""
    from formation.sim.controllers import parse_spec  # noqa: PLC0415

    name, _ = parse_spec(controller or sc.controller)
    steps = sc.duration / sc.period
    nf = len(sc.follower_ids)
    per_follower = FOLLOWER_STEP_S.get(name, max(FOLLOWER_STEP_S.values()))
    if sc.vision is not None:
        per_follower += VISION_CAMERA_STEP_S * len(sc.vision.cameras)
    return steps * (STEP_S + nf * per_follower + len(sc.robot_ids) * sc.substeps * SUBSTEP_S)


def check_time(sc, controllers: list[str | None], out=sys.stderr) -> float:
    """Refuses a run estimated beyond MAX_RUN_S; notes on `out` one beyond NOTE_AFTER_S.
    Returns the estimate [s] for all `controllers` together."""
    total = sum(estimate_seconds(sc, c) for c in controllers)
    what = (f"{sc.duration:g} s simulated ({sc.duration / sc.period:.3g} periods) with "
            f"{len(sc.robot_ids)} robots" + (", rendered cameras" if sc.vision is not None else ""))
    if total > MAX_RUN_S:
        raise UserError(f"{sc.file}: duration_s: {what} would take about {_duration(total)} here "
                        f"(the limit is {_duration(MAX_RUN_S)}); shorten the run or the team")
    if total > NOTE_AFTER_S:
        print(f"formation: note: {what}: expect about {_duration(total)}", file=out)
    return total
