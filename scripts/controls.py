"""The controls track, one command per figure: ``python scripts/controls.py pendulum`` (Figure 3)."""

from sonic_rgc.cli.controls import main

if __name__ == "__main__":
    main()
