"""Train a Rainbow agent on a level split: ``python scripts/train.py --split sonic1-split1``."""

from sonic_rgc.cli.train import main

if __name__ == "__main__":
    main()
