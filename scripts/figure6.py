"""Figure 6 of a run: ``python scripts/figure6.py runs/sonic1-split1-rgc-s0 [--out PATH]``."""

from sonic_rgc.cli.figures import main_figure6

if __name__ == "__main__":
    main_figure6()
