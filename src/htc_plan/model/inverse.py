"""Inverse kinematics of the centrifuge (the paper's section 6): the arm's motion that meets a
demanded |G| (steps 1-2) and the roll and pitch angles that turn it into the demanded direction
(steps 3-4). Used by the analytic planner, the demand's diagnosis and the optimal planner's
quasi-static warm start; the planners' docstrings say how they use them.

Step 1, the arm: |G|² = (d²ψ̇⁴ + d²ψ̈² + g²)/g² (6.2) fixes ψ̈ from ψ̇. Onsets use the root of
the quadratic 6.8; offsets are onsets in reversed time (arm_reversal). 6.7 drops the dt³ and
dt⁴ terms of (ψ̇ + ψ̈·dt)⁴, which leaves |G| off by ~1e-6 g at HTC-07's speeds; Newton steps on
the untruncated equation make ψ̇⁴ + ψ̈² = k hold to round-off.

Steps 3-4, roll and pitch, depart from the printed roots 6.17-6.19 and 6.24-6.26: squaring adds
spurious roots and arctan loses the branch (6.18 gives Gy with the wrong sign for |φ| < 90°, and
6.23/6.24 carry a sign typo). The equivalent, root-free forms (model.md) are used:
Gy = R·cos(φ + α), R = hypot(Gx0, Gz0), α = atan2(Gz0, Gx0), so φ = −α + arccos(Gy/R);
Gx = R'·sin(θ − β), R' = hypot(s, Gy0), β = atan2(Gy0, s), so θ = β + arcsin(Gx/R') for
Gz >= 0 and θ = β + π − arcsin(Gx/R') for Gz < 0. For Gx = 0 this is the paper's pitch
compensation θ = arctan(a_t / sqrt(a_n² + 1)) up to the sign convention of 5.1.
"""

from __future__ import annotations

import math

import numpy as np

from .kinematics import arm_frame_g


def arm_k(g_ref: np.ndarray, d: float, g: float) -> np.ndarray:
    """k = (a_A² − g²)/d² = ψ̇⁴ + ψ̈² (6.9) for each demand sample; 0 where |G| < 1 (rad⁴/s⁴)."""
    return np.maximum(np.sum(g_ref**2, axis=1) - 1.0, 0.0) * (g / d) ** 2


def onset_step(w: float, k: float, dt: float) -> float | None:
    """The arm acceleration (rad/s²) after speed w (rad/s) that meets k (rad⁴/s⁴) at the next
    sample, ψ̇ = w + ψ̈·dt: the + root of 6.8, polished by Newton steps on the untruncated
    (w + ψ̈·dt)⁴ + ψ̈² = k; None where 6.8 has no real root."""
    a2 = 1.0 + 6.0 * w * w * dt * dt
    disc = -2.0 * w**6 * dt * dt - w**4 + a2 * k
    if disc < 0.0:
        return None
    acc = (-2.0 * w**3 * dt + math.sqrt(disc)) / a2
    x = w + acc * dt
    residual = x**4 + acc * acc - k
    for _ in range(3):  # Newton; 6.8's root is close: its residual is O(dt³), one step mostly does
        slope = 4.0 * dt * x**3 + 2.0 * acc
        if slope <= 0.0:  # at or beside the vertex (a double root) a step would diverge
            break
        polished = acc - residual / slope
        y = w + polished * dt
        left = y**4 + polished * polished - k
        if abs(left) >= abs(residual):
            break
        acc, x, residual = polished, y, left
    return acc


def nearest_step(w: float, dt: float) -> float:
    """The arm acceleration (rad/s²) after speed w (rad/s) that brings ψ̇⁴ + ψ̈² nearest a k below
    every real root of 6.8: the vertex of its quadratic (truncated as 6.7 is: not polished, since
    the step is not exact anyway), where a demand's |G| falls faster than the arm can follow (|G|
    then stays above the demand there, and the plan stays one motion). Greedy: each such step
    is the nearest from where the arm is, not the path that returns to the demand soonest."""
    return -2.0 * w**3 * dt / (1.0 + 6.0 * w * w * dt * dt)


def repeat_ends(*columns: np.ndarray) -> list[int]:
    """For each sample i, the last sample j >= i up to which every column keeps its value at i (a
    NaN never does)."""
    n = len(columns[0])
    change = np.zeros(n, dtype=bool)
    change[-1:] = True
    for c in columns:
        change[:-1] |= ~(c[1:] == c[:-1])
    return np.minimum.accumulate(np.where(change, np.arange(n), n)[::-1])[::-1].tolist()


def _repeat_last(m: int, *lists: list) -> None:
    """Each list's last entry appended m times more: a repeated step, copied."""
    for values in lists:
        values += [values[-1]] * m


def _march(k: np.ndarray, dt: float, skip_repeats: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """March 6.8 through k; where no real root exists, restart at the quasi-static speed k^¼
    with zero acceleration (the one exact state there). Returns speed, acceleration, restarts.

    A step is a function of the speed before it and k: where a step left the speed unchanged
    and k repeats (a plateau, once the arm is there), every step up to the end of the repeat is
    the same one, and is copied instead of marched (skip_repeats; the same floats either way)."""
    ks = k.tolist()
    ends = repeat_ends(k) if skip_repeats else None
    w, a, reset = [ks[0] ** 0.25], [0.0], [False]
    i, n = 1, len(ks)
    while i < n:
        ki = ks[i]
        if ends is not None and i >= 2 and w[-1] == w[-2] and ki == ks[i - 1]:
            m = ends[i] + 1 - i
            _repeat_last(m, w, a, reset)
            i += m
            continue
        acc = onset_step(w[-1], ki, dt)
        if acc is None:
            w.append(ki**0.25)
            a.append(0.0)
            reset.append(True)
        else:
            w.append(w[-1] + acc * dt)
            a.append(acc)
            reset.append(False)
        i += 1
    return np.array(w), np.array(a), np.array(reset)


def arm_march(k: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Arm speed and acceleration (rad/s, rad/s²) by the forward march of 6.8 alone, each sample
    from the ones before it (what can be done live, without the demand's future): where |G|
    falls faster than the march can follow, it restarts at the quasi-static speed."""
    w, a, _ = _march(k, dt)
    return w, a


def arm_reversal(k: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Arm speed and acceleration (rad/s, rad/s²) exact in |G|, by a backward then a forward pass.

    The backward pass B marches 6.8 in reversed time (offsets become onsets). The forward pass
    marches 6.8 from the first sample, capped by B where B slows the arm: there it takes B's
    state, so the arm slows down ahead of each offset (see _reversal for where and how).
    """
    return _reversal(k, dt)


FLIP_MAX = 1e-3  # rad/s²: the largest ψ̈ a join flips (a tangential load step 2·d·ψ̈/g ≤ 0.0016 g at 8 m)
JOIN_WINDOW = 400  # samples a join is searched back (2 s at 200 Hz): the march stays O(N)


def between(rate: float, a0: float, a1: float) -> bool:
    """Whether a step's mean acceleration (rad/s²) lies between the accelerations at its ends, as
    verify's consistency check asks (up to round-off)."""
    slack = 1e-12 * (abs(rate) + abs(a0) + abs(a1) + 1.0)
    return min(a0, a1) - slack <= rate <= max(a0, a1) + slack


def _reversal(k: np.ndarray, dt: float, skip_repeats: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """The forward pass F over the backward pass B, sample by sample, publishing one pass's exact
    state (ψ̇, ψ̈) at each. F differences backward, B forward: along either the step's mean
    acceleration is an end's. Where they meet, the rules keep it between the two ends:

    - On B while B slows the arm (ψ̈ < 0): a slowing arm is marched stably only backwards
      (on ψ̈ = −sqrt(k − ψ̇⁴), dψ̈/dψ̇ > 0: a speed error grows forward in time), so F there
      oscillates about B or has no root; leaving B for F's lower samples would zig-zag.
      B is left at a restart (no real root of 6.8 in reversed time: B's next step is a jump).
    - F is capped by B only where B slows the arm. Where B speeds it up, B is the mirror case
      (F marches stably there, B oscillates about the quasi-static speed k^¼): B's speed there
      is its difference convention's (up to 2e-3 rad/s below F's in the stress demands), not a
      bound the future sets.
    - F joins B at the latest sample j since F left B (at most JOIN_WINDOW back) whose step from
      F, (ψ̇_B(j) − ψ̇(j−1))/dt, lies between ψ̈(j−1) and B's ψ̈(j), or between ψ̈(j−1) and
      −ψ̈_B(j) where |ψ̈_B(j)| ≤ FLIP_MAX (the arm's acceleration changes sign within the step;
      |G| depends on ψ̈² only, the tangential load's sign on ψ̈'s), the samples after j from B.
    - Where no such j exists (|G| falls faster than the arm can follow from F's state: a demand
      diagnose finds infeasible), F goes on, with the step nearest |G| where 6.8 has no root:
      |G| departs from the demand there, and the plan stays one motion.
    """
    wb, ab, reset = _march(k[::-1], dt, skip_repeats)
    wbl, abl, ks = wb[::-1].tolist(), (-ab[::-1]).tolist(), k.tolist()
    restart = reset[::-1].tolist()
    n = len(ks)
    w, a, on_b = [wbl[0]], [abl[0]], [True]
    # Steps taken by the first two rules below depend on F's state before them and on k, B and the
    # restart before them at i: where these repeat and a step left F's state unchanged, the steps
    # up to the end of the repeat are the same one, copied (the same floats as marching them).
    ends = repeat_ends(k, wb[::-1], ab[::-1], np.concatenate([[False], reset[::-1][:-1]])) if skip_repeats else None
    simple = False  # whether the last step was taken by the first two rules

    def join_sign(j: int) -> float | None:
        """+1 or −1 for B's acceleration at j where F's state at j − 1 may step to B's at j."""
        if on_b[j - 1] and not restart[j - 1]:
            return 1.0
        rate = (wbl[j] - w[j - 1]) / dt
        if between(rate, a[j - 1], abl[j]):
            return 1.0
        flipped_ok = abs(abl[j]) <= FLIP_MAX and (j + 1 >= n or between(abl[j], -abl[j], abl[j + 1]))
        return -1.0 if flipped_ok and between(rate, a[j - 1], -abl[j]) else None

    i = 0
    while i < n - 1:
        i += 1
        if (ends is not None and simple and i >= 2 and w[-1] == w[-2] and on_b[-1] == on_b[-2]
                and ends[i - 1] >= i):
            m = ends[i] + 1 - i
            _repeat_last(m, w, a, on_b)
            i += m - 1
            continue
        simple = True
        if on_b[-1] and abl[i] < 0.0 and not restart[i - 1]:
            w.append(wbl[i])
            a.append(abl[i])
            on_b.append(True)
            continue
        acc = onset_step(w[-1], ks[i], dt)
        if acc is not None and (w[-1] + acc * dt <= wbl[i] or abl[i] >= 0.0):
            w.append(w[-1] + acc * dt)
            a.append(acc)
            on_b.append(False)
            continue
        simple = False
        j, sign = i, join_sign(i)
        while sign is None and not on_b[j - 1] and not restart[j - 1] and i - j < JOIN_WINDOW:
            j -= 1
            sign = join_sign(j)
        if sign is None:  # no consistent join since F left B: F goes on, exact in |G| where it can be
            if acc is None:  # |G| changes faster than any step from here: the step nearest it
                acc = nearest_step(w[-1], dt)
            w.append(w[-1] + acc * dt)
            a.append(acc)
            on_b.append(False)
            continue
        del w[j:], a[j:], on_b[j:]
        for m in range(j, i + 1):
            w.append(wbl[m])
            a.append(sign * abl[m] if m == j else abl[m])
            on_b.append(True)
    return np.array(w), np.array(a)


def roll_angle(gy_ref: np.ndarray, gx0: np.ndarray) -> np.ndarray:
    """Roll (rad) from 5.3₂ with Gz0 = 1: φ = −α + arccos(Gy/R), unwrapped to be continuous."""
    r = np.hypot(gx0, 1.0)
    alpha = np.arctan2(1.0, gx0)
    return continuous(-alpha + np.arccos(np.clip(gy_ref / r, -1.0, 1.0)))


def pitch_angle(gx_ref: np.ndarray, gz_ref: np.ndarray, s: np.ndarray, gy0: np.ndarray) -> np.ndarray:
    """Pitch (rad) from 5.3₁, the branch set by the sign of the demanded Gz (held through 0)."""
    r = np.hypot(s, gy0)
    beta = np.arctan2(gy0, s)
    x = np.arcsin(np.clip(np.divide(gx_ref, r, out=np.zeros_like(r), where=r > 0), -1.0, 1.0))
    sign = np.sign(gz_ref)
    nonzero = np.flatnonzero(sign)
    if nonzero.size == 0:
        sign[:] = 1.0
    else:  # carry the last non-zero sign forward (and the first one backward)
        idx = np.maximum.accumulate(np.where(sign != 0, np.arange(len(sign)), 0))
        idx[: nonzero[0]] = nonzero[0]
        sign = sign[idx]
    raw = np.where(sign >= 0, beta + x, beta + np.pi - x)
    # Where s and Gy0 both vanish (the whole load along Gy) the pitch does not act on G: hold it.
    free = r < 1e-9 * np.maximum(1.0, np.abs(gx_ref) + np.abs(gz_ref))
    if free.any():
        keep = np.maximum.accumulate(np.where(free, 0, np.arange(len(raw))))
        raw = np.where(free & (keep == 0) & free[0], 0.0, raw[keep])
    return continuous(raw)


def continuous(angle: np.ndarray) -> np.ndarray:
    """Angles (rad) made continuous in time, starting within (−π, π], as far from ±2π as can be."""
    return np.unwrap(np.mod(angle + np.pi, 2 * np.pi) - np.pi)


def cabin_angles(g_ref: np.ndarray, psi_d: np.ndarray, psi_dd: np.ndarray, d: float, g: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Roll and pitch (rad) that turn the arm's load (eq 5.1 from ψ̇, ψ̈) into the demanded
    direction g_ref (n×3, g): steps 3-4, φ from Gy, then θ from Gx and the sign of Gz."""
    gx0, gy0, gz0 = arm_frame_g(psi_d, psi_dd, d, g)
    phi = roll_angle(g_ref[:, 1], gx0)
    s = gx0 * np.sin(phi) + gz0 * np.cos(phi)
    return phi, pitch_angle(g_ref[:, 0], g_ref[:, 2], s, gy0)
