"""``python -m iiobs.native``: build the engine now (cached) instead of at the first run, and say
where it is, or, in one line, why it cannot be built."""

import sys
import time

from ..errors import EngineError
from . import library, library_file


def main() -> int:
    start = time.perf_counter()
    try:
        library(verbose=True)
    except EngineError as exc:
        print(f"iiobs: {exc}", file=sys.stderr)
        return 2
    print(
        f"iiobs: engine ready in {time.perf_counter() - start:.1f} s: {library_file()}",
        file=sys.stderr,
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
