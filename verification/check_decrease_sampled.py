"""Lyapunov decrease (28), (37) on sampled states, and the cvxpy LP for the best constants.

    python verification/check_decrease_sampled.py [N_SAMPLES]
"""

import json
import sys

import numpy as np

from drake_fxt.config import load_config
from drake_fxt.verification.applicability import law_of
from drake_fxt.verification.bounds import aux_rates
from drake_fxt.verification.sampled import aux_pointwise, fit_rates, sample_hbar

if __name__ == "__main__":
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
    P = law_of(load_config())
    c = aux_pointwise(P, sample_hbar(np.random.default_rng(0), n, P.n, 10.0))
    r = aux_rates(P)
    print(json.dumps({"V1": c.summary(),
                      "lp": fit_rates(c.V, c.Vdot, r.a, r.b, ref=(r.alpha, r.beta)),
                      "paper": {"alpha": r.alpha, "beta": r.beta}}, indent=2))
