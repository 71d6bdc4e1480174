"""TAC trials spread over worker processes equal the same trials run in this process.

Each trial is seeded by itself alone (the user's noise and the camera), so a local Dask
cluster's outcomes, gathered out of order, are the in-process ones, in the tasks' order.
"""

from __future__ import annotations

import numpy as np
import pytest

from softwrist.model.params import WristParams
from softwrist.simulation.study import with_payload
from softwrist.simulation.user import UserSettings
from softwrist.simulation.user.tac import TacTask, tac_trials


def test_pool_outcomes_equal_the_in_process_ones() -> None:
    pytest.importorskip("distributed")
    from softwrist.campaign.tac import run_tac

    trials = tac_trials(np.random.default_rng(5), 2, [0.2], dwell=0.1, timeout=1.0)
    wrist = with_payload(WristParams(), True)
    tasks = [TacTask(d, k, t, wrist, UserSettings()) for d in ("robust", "pi-travel")
             for k, t in enumerate(trials)]  # fmt: skip
    here = run_tac(tasks, workers=1)
    seen: list[int] = []
    pool = run_tac(tasks, workers=2, progress=lambda done, total: seen.append(done))
    assert seen == list(range(1, len(tasks) + 1))
    key = [(o.design, o.index, o.completed, o.diverged, o.time, o.overshoot, o.path)
           for o in here]  # fmt: skip
    assert key == [(o.design, o.index, o.completed, o.diverged, o.time, o.overshoot, o.path)
                   for o in pool]  # fmt: skip
