"""Evaluate a trained agent: ``python scripts/evaluate.py runs/sonic1-split1-rgc-s0 --levels test``."""

from sonic_rgc.cli.evaluate import main

if __name__ == "__main__":
    main()
