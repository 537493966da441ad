"""Lyapunov decrease (28), (37), (52) along a run: violations, worst margin, attribution.

    python verification/check_decrease_trajectory.py RUN_DIR

(28) needs hbar and (37) the paper controller's S1 and s; a check whose signals
the run lacks is reported as not applicable.  (52) also needs theta*, eps* from
the RBF fit (``check_assumptions.py``) and is left to ``drake-fxt verify``.
"""

import json
import sys

from drake_fxt.outputs import read_run
from drake_fxt.verification.applicability import THEOREM2, why_not
from drake_fxt.verification.trajectory import V1_SIGNALS, V2_SIGNALS, check_v1, check_v2

if __name__ == "__main__":
    res = read_run(sys.argv[1])
    present = set(res.signals)
    na1 = why_not(res.config, present, V1_SIGNALS)
    na2 = why_not(res.config, present, V2_SIGNALS, ablations=THEOREM2, paper_run=True)
    print(json.dumps([check_v1(res).summary() if na1 is None else {"not_applicable": na1},
                      check_v2(res).summary() if na2 is None else {"not_applicable": na2}],
                     indent=2))
