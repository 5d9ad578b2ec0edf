"""``run_demo`` (``scripts/run_demo``): the demo's entry point; the demo itself is :mod:`nimblenav.demo`."""
from __future__ import annotations

import sys
from typing import Optional, Sequence

from nimblenav.demo.run import run


def main(argv: Optional[Sequence[str]] = None) -> None:
    """Run the demo (see :mod:`nimblenav.demo.run`) and exit with its status."""
    sys.exit(run(list(sys.argv[1:] if argv is None else argv)))
