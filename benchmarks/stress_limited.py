"""The limited planner on seeded random demands: how many plans fail `verify`, split by check;
how many leave the roll or pitch range; how often an acceleration column jumps from one limit to
the other between two samples (chatter), and the ruckig fallbacks. The demands are
stress.py's generators.

    python benchmarks/stress_limited.py [--count 300] [--seed 7] [--generator mixed|ramps]
"""

from __future__ import annotations

import argparse
import collections
import platform
import time
from datetime import date

import numpy as np
from stress import GENERATORS

from htc_plan.checks.verify import CHAINS, verify
from htc_plan.planners.limited import plan_limited

JOINT_CHECKS = ("acceleration", "consistency", "jerk", "angle", "speed")
AT_LIMIT = 0.99  # an acceleration within 1 % of its limit is at the limit


def chatter(acc: np.ndarray, limit: float) -> int:
    """Sample-to-sample sign flips between the two acceleration limits (count)."""
    at = np.abs(acc) >= AT_LIMIT * limit
    return int(np.sum(at[1:] & at[:-1] & (np.sign(acc[1:]) != np.sign(acc[:-1]))))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--count", type=int, default=300)
    ap.add_argument("--seed", type=int, default=7)
    ap.add_argument("--generator", choices=sorted(GENERATORS), default="ramps")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    problems = [GENERATORS[args.generator](rng, i) for i in range(args.count)]
    failed, joint_failed, ranges, fallbacks = collections.Counter(), 0, collections.Counter(), 0
    passed = 0
    flips, flip_plans, times = collections.Counter(), 0, []
    for p in problems:
        start = time.perf_counter()
        plan = plan_limited(p)
        times.append(time.perf_counter() - start)
        v = verify(plan, p.machine)
        names = {c.name for c in v.violated}
        passed += not names
        failed.update(names)
        joint_failed += any(n.split(".")[-1] in JOINT_CHECKS for n in names)
        fallbacks += plan.solver.extra["fallback_steps"]
        for joint in p.machine.joints:
            if joint.min_angle is not None:
                angle = plan.column(CHAINS[joint.name][0])
                ranges[joint.name] += bool(np.any((angle < joint.min_angle) | (angle > joint.max_angle)))
        n_flips = {j.name: chatter(plan.column(CHAINS[j.name][2]), j.max_acceleration) for j in p.machine.joints}
        flips.update(n_flips)
        flip_plans += any(n_flips.values())
    n = len(problems)
    print(f"# {date.today()} · {platform.machine()} · generator {args.generator} · seed {args.seed} · {n} demands\n")
    print(f"- plans passing verify: {passed} ({100 * passed / n:.1f} %)")
    print(f"- plans failing verify on a joint check (acceleration, consistency, jerk, angle, speed): "
          f"{joint_failed} ({100 * joint_failed / n:.1f} %)")
    print(f"- plans out of range: roll {ranges['roll']}, pitch {ranges['pitch']}")
    print("- acceleration flips between the limits from one sample to the next: "
          + ", ".join(f"{j} {flips[j]}" for j in ("arm", "roll", "pitch")) + f" (in {flip_plans} plans)")
    print(f"- ruckig fallback steps: {fallbacks}; median {np.median(times):.3f} s, max {max(times):.3f} s a plan\n")
    print("| check | plans failing it | % |")
    print("|---|---|---|")
    for name, k in sorted(failed.items(), key=lambda kv: (-kv[1], kv[0])):
        print(f"| {name} | {k} | {100 * k / n:.1f} |")


if __name__ == "__main__":
    main()
