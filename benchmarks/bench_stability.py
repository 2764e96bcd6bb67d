"""Time of ``wingman stability paper``, split into its parts (LMIs, margins, checks).

Target (issue 3): under 10 s in all on the 2-core machine. The parts are the Jensen LMI
bisection, the Wirtinger and second-order Bessel-Legendre bisections, the interval (time-varying
delay) bisection, the sampled loop's margin scan and the spectral and simulated checks.
``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

from wingman.validation.loop.scenario import load_scenario
from wingman.validation.studies.certify import stability_result

MARGINS = (
    "exact_delay_margin_s",
    "discrete_delay_margin_s",
    "lmi_max_tau_s",
    "lmi_wirtinger_max_tau_s",
    "lmi_bessel_max_tau_s",
    "lmi_interval_max_tau_s",
)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenario", default="paper")
    parser.add_argument("--no-simulate", action="store_true")
    args = parser.parse_args()
    start = time.perf_counter()
    res = stability_result(load_scenario(args.scenario), not args.no_simulate)
    total = time.perf_counter() - start
    out = {
        "total_s": total,
        **{f"{k}_s": v for k, v in res["timing_s"].items()},
        "lmi_solves": res["solver"]["solves"],
        **{k: res[k] for k in MARGINS},
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"stability {args.scenario}: {total:.2f} s in all (target < 10 s)")
    for key, value in res["timing_s"].items():
        print(f"  {key:18s} {value:7.3f} s")
    print(f"  ({res['solver']['solves']} Jensen LMI solves with {res['solver']['name']})")
    for key in MARGINS:
        value = res[key]
        print(f"  {key:26s} {'-' if value is None else f'{value:.4f}'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
