"""Train and evaluate a sweep: ``python scripts/sweep.py DIR --splits sonic1-split1 --num-seeds 3``."""

from sonic_rgc.cli.sweep import main

if __name__ == "__main__":
    main()
