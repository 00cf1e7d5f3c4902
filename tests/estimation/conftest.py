"""Make the synthetic generator of the EKF tests (``ekf_synthetic``) importable by name."""

import sys
from pathlib import Path

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
