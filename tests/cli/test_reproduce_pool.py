"""``softwrist reproduce`` runs under any process start method: its work items pickle."""

from __future__ import annotations

import argparse
import pickle

from softwrist.cli import reproduce


def test_study_cases_and_worker_survive_pickling() -> None:
    cases = reproduce._cases(argparse.Namespace(wrist=None, controller=None))
    assert len(cases) == 6
    back = pickle.loads(pickle.dumps(cases))
    assert repr(back) == repr(cases)  # every field of every case, nested dataclasses included
    assert pickle.loads(pickle.dumps(reproduce._work)) is reproduce._work
