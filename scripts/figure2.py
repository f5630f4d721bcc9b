"""Figure 2 of a sweep: ``python scripts/figure2.py sweeps/sonic1 [--out-dir DIR] [--reps N]``."""

from sonic_rgc.cli.figures import main_figure2

if __name__ == "__main__":
    main_figure2()
