"""Benchmarks entry point: ``python benchmarks/run.py [--quick] [--out DIR]`` (= ``iiobs bench``).

Writes benchmarks/RESULTS.md and benchmarks/cost_vs_n.png; see iiobs/bench.py for what is
measured.
"""

import sys

from iiobs.bench import main

if __name__ == "__main__":
    sys.exit(main())
