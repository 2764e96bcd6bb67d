"""The benchmarks' own instruments measure what they say."""

import importlib.util
import os
from pathlib import Path

from wingman.aircraft.adapter import JSBSimAircraft
from wingman.aircraft.plant import JSBSimPlant

BENCHMARKS = Path(__file__).parents[1] / "benchmarks"


def _module(name: str):
    spec = importlib.util.spec_from_file_location(name, BENCHMARKS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_jsbsim_meter_counts_every_step_of_a_run_and_puts_the_classes_back(tmp_path):
    from wingman.validation.loop.flight import fly_alone
    from wingman.validation.loop.scenario import load_aircraft, load_scenario

    bench = _module("bench_validate")
    saved = (JSBSimAircraft.run, JSBSimPlant.__init__, JSBSimPlant.close)
    s = load_scenario("small-signal", {"simulation.horizon_s": 2.0, "criterion.cap_s": 2.0})
    with bench._JSBSimMeter(tmp_path) as meter:
        run = fly_alone(s, load_aircraft("c172p"), logs=False)
        pid = os.fork()  # a pool's worker forked now counts its own work, not this process's
        if pid == 0:
            os._exit(0 if meter.totals["aircraft_steps"] == 0 else 1)
        assert os.waitpid(pid, 0)[1] == 0
    assert (JSBSimAircraft.run, JSBSimPlant.__init__, JSBSimPlant.close) == saved
    t = meter.totals
    periods = len(run.t_s) - 1  # 5 aircraft, 2 JSBSim steps per 60 Hz period
    assert t["aircraft_steps"] == 5 * 2 * periods and t["plants"] == 1
    assert 0 < t["integration_s"] < t["plants_s"]
    assert abs(t["plants_python_s"] - (t["plants_s"] - t["integration_s"])) < 1e-9
