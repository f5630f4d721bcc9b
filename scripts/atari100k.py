"""The Atari 100k table: ``python scripts/atari100k.py draw docs/results/atari100k``."""

from sonic_rgc.cli.atari import main

if __name__ == "__main__":
    main()
