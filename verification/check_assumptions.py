"""|u - v| against U, and theta*, eps* from a least-squares RBF fit of f(Z) on a run.

    python verification/check_assumptions.py RUN_DIR
"""

import json
import sys

from drake_fxt.outputs import read_run
from drake_fxt.verification.assumptions import estimate_constants, saturation_defect
from drake_fxt.verification.trajectory import derivatives

if __name__ == "__main__":
    res = read_run(sys.argv[1])
    est = estimate_constants(res, derivatives(res))
    print(json.dumps({"saturation": saturation_defect(res), "rbf_fit": est}, indent=2))
