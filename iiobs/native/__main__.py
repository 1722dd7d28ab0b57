"""``python -m iiobs.native``: build the C++ library and compile the lockstep loop now (both
cached), instead of at the first run; prints where they are, or why there is none."""

import sys
import time

from . import load, unavailable_reason, _state


def main() -> int:
    start = time.perf_counter()
    if not load(verbose=True):
        print(f"iiobs.native: not available: {unavailable_reason()}; runs use the Python loop",
              file=sys.stderr)
        return 0  # iiobs works without it, more slowly
    from ..scenario import paper_scenario, resolve, simulate

    setup = resolve(paper_scenario())
    result = simulate(setup, "observer", duration=0.01)
    print(f"iiobs.native: {_state['path']}; lockstep loop compiled "
          f"({result.info['engine']}) in {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
