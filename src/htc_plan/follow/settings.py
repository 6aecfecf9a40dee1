"""The follower's settings (FollowSettings): its cycle rate, tracking horizon and control step,
preview, watchdog, deadline, stop onset and the tracking's weights."""

from __future__ import annotations

from dataclasses import dataclass

BEYOND_PREVIEW_S = 2.0  # the tracking horizon's reach past the preview (s)
TRACK_INTERVALS = 60  # at most this many intervals in a previewed tracking horizon (its default step)


@dataclass(frozen=True)
class FollowSettings:
    """rate_hz: control cycles per second; horizon_s, control_dt_s: the tracking horizon (default
    2 s past the preview) and its control step (control_step: by default 0.05 s with a preview,
    coarser past 60 intervals, and 0.1 s without; a known future is tracked closer on the finer
    grid, 1.41 against 1.77 times the offline optimum's largest error on suborbital-blue with
    1 s of it, while without one the finer grid falls back about twice as often on random
    pilot-like streams); preview_s: how far ahead commands are known;
    watchdog_s: silence (s) after which the follower stops; extrapolate_s: how far the command
    is extrapolated at its last rate of change where no preview is given (0: held);
    preview_trend_g_per_s: how far the command is carried past the preview's end at the
    preview's last rate of change, in g per second of preview (0: held there; near 1 g the
    arm's speed goes as the square root of the horizontal G, so a return to 1 g needs the most
    notice: with 1 s of preview soyuz-ballistic-reentry's is tracked within 1.3 against 2.9
    times the offline optimum's largest error); deadline_s:
    a cycle's compute time after which its answer is discarded (default the cycle, 1/rate_hz);
    stop_onset_g_per_s: the stop's onset rate (default the machine file's [stop] onset_g_per_s,
    else its Gz limit); steady_weight: the tracking horizon's weight on the distance from a
    steady spin (declaration's "steady" term; without it, a held |G| is tracked as well by the
    arm swinging to and fro with the cabin turning, which the horizon can fall into); max_iter:
    iterations per tracking solve (it runs to them or to its tolerance, the cycle's time only a
    guard: 8, where 15 took the random streams' p99 from 7.0 to 9.0 ms; with 1 s of preview
    soyuz-ballistic-reentry and push-pull-banks read 0.0021 and 1.009 g with 8 on the 20 ms
    cycle, 0.0022 and 1.008 with 15 on a generous deadline, and push-pull-banks 2.67 with 3)."""

    rate_hz: float = 50.0
    horizon_s: float | None = None
    control_dt_s: float | None = None
    preview_s: float = 0.0
    watchdog_s: float = 0.5
    deadline_s: float | None = None
    stop_onset_g_per_s: float | None = None
    max_iter: int = 8
    extrapolate_s: float = 0.3
    preview_trend_g_per_s: float = 0.3
    steady_weight: float = 1e-4

    @property
    def dt(self) -> float:
        return 1.0 / self.rate_hz

    @property
    def deadline(self) -> float:
        """A cycle's compute time (s) after which its answer is discarded: deadline_s, else the cycle."""
        return self.deadline_s or self.dt

    @property
    def control_step(self) -> float:
        """The tracking horizon's control step (s): control_dt_s, else 0.1 without a preview, and
        with one 0.05 or coarser to keep to TRACK_INTERVALS (a longer horizon's solve, cut short
        at its time share, flipped the cabin on push-pull-banks with 2 s of preview at 0.05 s)."""
        if self.control_dt_s is not None:
            return self.control_dt_s
        return max(0.05, self.horizon / TRACK_INTERVALS) if self.preview_s > 0 else 0.1

    @property
    def horizon(self) -> float:
        """The tracking horizon (s): horizon_s, else BEYOND_PREVIEW_S past the preview (an end
        within the preview's reach leaves the last of it unused: nothing after it is weighed)."""
        return self.horizon_s if self.horizon_s is not None else self.preview_s + BEYOND_PREVIEW_S
