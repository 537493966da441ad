"""|u - v| against U, and theta*, eps* from a least-squares RBF fit of f(Z) on a run.

    python verification/check_assumptions.py RUN_DIR

The fit rebuilds q_ddot from the paper's closed loop, so it needs a run of the
whole paper controller on the nominal arm; otherwise it says why not.
"""

import json
import sys

from drake_fxt.outputs import read_run
from drake_fxt.verification.applicability import THEOREM3, why_not
from drake_fxt.verification.assumptions import estimate_constants, saturation_defect
from drake_fxt.verification.trajectory import STATE_SIGNALS, derivatives

if __name__ == "__main__":
    res = read_run(sys.argv[1])
    na = why_not(res.config, set(res.signals), STATE_SIGNALS, ablations=THEOREM3,
                 paper_run=True, nominal_arm=True)
    fit = estimate_constants(res, derivatives(res)) if na is None else {"not_applicable": na}
    print(json.dumps({"saturation": saturation_defect(res), "rbf_fit": fit}, indent=2))
