"""``python -m nimblenav.hosts clean [FOLDER]``: remove the namespaces (and what runs in them) that a
killed multi-host run left: those in FOLDER's state file, else every ``nnh-*`` one whose owner is gone."""
from __future__ import annotations

import argparse
import sys
from typing import Optional, Sequence

from nimblenav.hosts.cluster import clean
from nimblenav.hosts.netns import HostError


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m nimblenav.hosts", description=__doc__)
    parser.add_argument("command", choices=("clean",))
    parser.add_argument("folder", nargs="?", default="", help="a run's folder (its cluster.json)")
    args = parser.parse_args(argv)
    try:
        removed = clean(args.folder, all_dead=not args.folder)
    except HostError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"removed {len(removed)} namespace(s){': ' + ', '.join(removed) if removed else ''}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
