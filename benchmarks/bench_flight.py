"""JSBSim closed loop vs bare ``fdm.run()``: the cost of everything Wingman adds per step.

The closed loop is ``wingman fly small-signal`` on the JSBSim plant only (observer, controller,
delay lines, Appendix A inversion, inner loops and every JSBSim step of 5 aircraft); the bare
loop runs ``fdm.run()`` on 5 trimmed aircraft for the same number of steps, in the same process.
``--json`` prints ``{"closed_loop_steps_per_s", "bare_steps_per_s", "ratio"}`` (steps are
aircraft-steps). Target (issue 4): ratio >= 0.5. It also prints JSBSim's own share of the
closed loop's time (its ``run()`` calls timed inside the same run): manoeuvring aircraft cost
JSBSim more per step than the trimmed ones of the bare loop.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

from aircraft.adapter import JSBSimAircraft
from validation.flight import FDM_DT_S, adapt_to_aircraft, jsbsim_factory
from validation.scenario import load_aircraft, load_scenario
from validation.simulate import simulate


def measure(scenario: str, aircraft: str, horizon_s: float, rate_hz: int) -> dict[str, float]:
    config = load_aircraft(aircraft)
    overrides = {"simulation.horizon_s": horizon_s, "simulation.rate_hz": rate_hz}
    s = adapt_to_aircraft(load_scenario(scenario, overrides), config)
    n_aircraft = s.n_followers + 1
    steps = round(horizon_s / FDM_DT_S)
    in_fdm = [0.0]
    plain_run = JSBSimAircraft.run

    def timed_run(self: JSBSimAircraft, n: int) -> None:  # time JSBSim's own share of the loop
        start = time.perf_counter()
        plain_run(self, n)
        in_fdm[0] += time.perf_counter() - start

    JSBSimAircraft.run = timed_run
    try:
        t0 = time.perf_counter()
        simulate(s, jsbsim_factory(s, config))
        closed = time.perf_counter() - t0
    finally:
        JSBSimAircraft.run = plain_run
    fleet = [
        JSBSimAircraft(
            config.model,
            FDM_DT_S,
            math.radians(47),
            math.radians(8),
            config.trim.altitude_m,
            config.trim.speed_mps,
            math.radians(90),
            config.trim.mixture,
            i,
        )
        for i in range(n_aircraft)
    ]
    t0 = time.perf_counter()
    for _ in range(steps):
        for ac in fleet:
            ac.fdm.run()
    bare = time.perf_counter() - t0
    closed_rate = n_aircraft * steps / closed
    bare_rate = n_aircraft * steps / bare
    return {
        "closed_loop_steps_per_s": closed_rate,
        "bare_steps_per_s": bare_rate,
        "ratio": closed_rate / bare_rate,
        "jsbsim_share_of_closed_loop": in_fdm[0] / closed,
        "jsbsim_us_per_step_in_loop": in_fdm[0] / (n_aircraft * steps) * 1e6,
        "bare_us_per_step": bare / (n_aircraft * steps) * 1e6,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--scenario", default="small-signal")
    parser.add_argument("--aircraft", default="c172p")
    parser.add_argument("--horizon", type=float, default=60.0)
    parser.add_argument("--rate", type=int, default=60, help="control rate in Hz")
    args = parser.parse_args()
    res = measure(args.scenario, args.aircraft, args.horizon, args.rate)
    if args.json:
        print(json.dumps(res))
        return 0
    print(
        f"JSBSim at 120 Hz, control at {args.rate} Hz, 5 x {args.aircraft}, {args.scenario}, "
        f"{args.horizon:.0f} s:"
    )
    print(f"  closed loop  {res['closed_loop_steps_per_s']:10.0f} aircraft-steps/s")
    print(f"  bare run()   {res['bare_steps_per_s']:10.0f} aircraft-steps/s")
    print(f"  ratio        {res['ratio']:10.2f}   (target >= 0.5)")
    print(
        f"  JSBSim's own share of the closed loop {res['jsbsim_share_of_closed_loop']:.2f} "
        f"({res['jsbsim_us_per_step_in_loop']:.1f} us/step manoeuvring, "
        f"{res['bare_us_per_step']:.1f} us/step trimmed)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
