"""Two live sides stepped in lock step without a network (each takes the other's message the
step it is sent, faster than any delay brings it), for the tests that compare them with the
simulated run."""

from __future__ import annotations

import numpy as np

from iiobs.live.options import ROLES, LiveOptions
from iiobs.live.session import SideFiles, merge
from iiobs.live.side import LiveSide
from iiobs.scenario import prepare_run
from iiobs.teleop import run_batch


def lockstep(setup, feedback: str, duration: float):
    """The two sides, their logs (in memory), these merged, and the simulated run of
    ``setup``, whose every series the merged run is checked to equal to the bit."""
    sides = [LiveSide(prepare_run(setup, feedback, duration), LiveOptions(r)) for r in ROLES]
    for k in range(sides[0].plan.steps + 1):
        for side in sides:
            side.begin_step(k)
            side.run.step(k)
        for side, peer in zip(sides, sides[::-1]):
            assert side.take(k, peer.reading.copy())
    for side in sides:
        side.close()
    logs = []
    for side in sides:
        res = side.run.result(1.0, "live", None, 1)
        info = {**res.info.as_dict(), "divergence": res.diverged}
        logs.append(SideFiles({"t": res.t, **res.series}, {"timing": {}, "info": info}))
    merged = merge(prepare_run(setup, feedback, duration), *logs, 1.0)
    simulated = run_batch([prepare_run(setup, feedback, duration)])[0]
    assert list(merged.series) == list(simulated.series)
    for key, values in simulated.series.items():
        np.testing.assert_array_equal(merged[key], values, err_msg=key)
    return sides, logs, merged, simulated
