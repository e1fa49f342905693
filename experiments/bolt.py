"""The paper's grid for Bolt (see grid.py): python experiments/bolt.py --steps N [--address RAY_ADDRESS]."""
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from grid import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main("bolt", (1.05, 2.10)))
