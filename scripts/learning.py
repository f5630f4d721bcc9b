"""The CPU-scale benchmark's report: ``python scripts/learning.py STORE --random-dir DIR [--out-dir DIR]``."""

from sonic_rgc.cli.figures import main_learning

if __name__ == "__main__":
    main_learning()
