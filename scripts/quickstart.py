"""The README's main command: train RgC briefly on sonic1-split1 (synthetic), evaluate, print a table."""

from sonic_rgc.cli.quickstart import main

if __name__ == "__main__":
    main()
