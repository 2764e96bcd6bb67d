"""Time of ``wingman stability paper``, split into LMI bisection, exact margin and checks.

Target (issue 3): under 10 s in all on the 2-core machine. ``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from validation.loop.scenario import load_scenario
from validation.studies.certify import stability_result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenario", default="paper")
    args = parser.parse_args()
    start = time.perf_counter()
    res = stability_result(load_scenario(args.scenario))
    total = time.perf_counter() - start
    out = {
        "total_s": total,
        **{f"{k}_s": v for k, v in res["timing_s"].items()},
        "lmi_solves": res["solver"]["solves"],
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"stability {args.scenario}: {total:.2f} s in all (target < 10 s)")
    for key, value in res["timing_s"].items():
        print(f"  {key:18s} {value:7.3f} s")
    print(f"  ({res['solver']['solves']} LMI solves with {res['solver']['name']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
