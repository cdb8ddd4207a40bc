"""Where the real third-party data (Shelf, CMU motion capture, ...) lies for benchmarks and calibration
scripts: `../shared/data` beside a source checkout. The product itself never needs it."""
from pathlib import Path

SHARED_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
