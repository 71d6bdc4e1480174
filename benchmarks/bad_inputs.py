"""The bad-input catalog (``tests/cli/test_bad_input_catalog.py``) run whole: counts per category.

Run:  .venv/bin/python benchmarks/bad_inputs.py [--category NAME]

Every case of the catalog's table goes through the real command line (in-process, the signals
in a real process by a real signal), as the tests run it, and the table printed gives, per
category, the cases tried, how many ended as their row says (exit status 2 with one line naming
the bad thing, nothing written; a signal: 128 + it, one line) and what the others did
("accepted", "exit 1", "traceback", "not one line", "does not name the field", "left files").
"""

from __future__ import annotations

import argparse
import contextlib
import io
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "cli"))

import numpy as np
import test_bad_input_catalog as catalog


def main() -> None:
    """Run the catalog (``--category``: one category only) and print the counts."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--category", choices=catalog.CATEGORIES, default=None)
    args = parser.parse_args()
    if args.category is not None:
        catalog.CASES = [c for c in catalog.CASES if c.cls == args.category]
        if args.category != "signals":
            catalog.SIGNALS = ()
    root = Path(tempfile.mkdtemp(prefix="softwrist-bad-inputs-"))
    try:
        with warnings.catch_warnings(), contextlib.redirect_stdout(io.StringIO()):
            warnings.simplefilter("ignore")
            counts = catalog.report(root)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    if args.category is not None:
        counts = {k: v for k, v in counts.items() if sum(v.values())}
    catalog.print_report(counts)


if __name__ == "__main__":
    np.seterr(all="ignore")
    main()
