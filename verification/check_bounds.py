"""Settling-time bounds T1 (25) and T2 (31): printed, corrected and tight, for a config.

    python verification/check_bounds.py [CONFIG]
"""

import json
import sys

from drake_fxt.config import load_config
from drake_fxt.verification.applicability import law_of
from drake_fxt.verification.bounds import theorem_bounds

if __name__ == "__main__":
    P = law_of(load_config(sys.argv[1] if len(sys.argv) > 1 else None))
    print(json.dumps(theorem_bounds(P), indent=2))
