"""Settling time against |x0| over 8 decades, for the auxiliary system and the surface.

    python verification/check_fixed_time.py [POINTS_PER_DECADE]
"""

import json
import sys

from drake_fxt.config import load_config
from drake_fxt.verification.applicability import law_of
from drake_fxt.verification.sweeps import sweep

if __name__ == "__main__":
    k = int(sys.argv[1]) if len(sys.argv) > 1 else 2
    print(json.dumps(sweep(law_of(load_config()), points_per_decade=k), indent=2))
