"""``python -m twin`` = the ``twin`` console script."""
import sys

from twin.cli import main

if __name__ == "__main__":   # guard: the MCAP writer process (spawn) imports this module again
    sys.exit(main())
