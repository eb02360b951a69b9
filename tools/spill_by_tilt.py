"""Print the spill table of docs/model.md: the proposed model tilted by beta toward +x and
shaken along the tilt for 4 s (``spill_run`` of ``tests/hybrid/test_proposed_model.py``, which
asserts the trend), spilled volume against beta.

Run from the repository root: ``python tools/spill_by_tilt.py [BETA_DEG ...]`` (default 20 30 35 40 45 50).
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests" / "hybrid"))

from test_proposed_model import spill_run  # noqa: E402

if __name__ == "__main__":
    betas = [float(b) for b in sys.argv[1:]] or [20, 30, 35, 40, 45, 50]
    spilled = [spill_run(b).volumes()["spilled"] * 1e6 for b in betas]
    print("| β | " + " | ".join(f"{b:g}°" for b in betas) + " |")
    print("|---|" + "---:|" * len(betas))
    print("| spilled cm³ (of 300) | " + " | ".join(f"{v:.1f}" for v in spilled) + " |")
