"""TAC trials spread over processes: a local Dask cluster of the campaign's kind.

:func:`run_tac` runs :func:`~softwrist.simulation.user.tac.run_tac_trial` for every task,
in this process for one worker, else on :func:`~softwrist.campaign.runner.open_client`'s local
cluster of single-threaded worker processes (each trial is its own task: a trial takes about
a second, far above Dask's cost of a task). A trial's outcome does not depend on where it ran:
it is seeded by its trial alone.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence

from distributed import as_completed

from softwrist.campaign.runner import open_client
from softwrist.simulation.user.tac import TacOutcome, TacTask, run_tac_trial

__all__ = ["run_tac"]


def _quiet(task: TacTask) -> TacOutcome:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # a ringing design's observer warns of a mismatch
        return run_tac_trial(task)


def run_tac(
    tasks: Sequence[TacTask],
    workers: int = 1,
    progress: Callable[[int, int], None] | None = None,
) -> list[TacOutcome]:
    """The outcomes of ``tasks``, in their order, run on ``workers`` processes (module
    docstring); ``progress(done, total)`` after each trial."""
    total = len(tasks)
    if workers <= 1 or total <= 1:
        out = []
        for task in tasks:
            out.append(_quiet(task))
            if progress is not None:
                progress(len(out), total)
        return out
    found: dict[int, TacOutcome] = {}
    with open_client(None, min(workers, total)) as client:
        futures = client.map(_quiet, list(tasks), pure=False)
        where = {f.key: k for k, f in enumerate(futures)}
        for future in as_completed(futures):
            found[where[future.key]] = future.result()
            future.release()
            if progress is not None:
                progress(len(found), total)
    return [found[k] for k in range(total)]
