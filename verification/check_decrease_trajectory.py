"""Lyapunov decrease (28), (37) along a run: violations, worst margin, attribution.

    python verification/check_decrease_trajectory.py RUN_DIR
"""

import json
import sys

from drake_fxt.outputs import read_run
from drake_fxt.verification.trajectory import check_v1, check_v2, derivatives

if __name__ == "__main__":
    res = read_run(sys.argv[1])
    d = derivatives(res)
    print(json.dumps([check_v1(res, d).summary(), check_v2(res).summary()], indent=2))
