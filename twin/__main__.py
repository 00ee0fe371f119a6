"""``python -m twin`` = the ``twin`` console script."""
import sys

from twin.cli import main

sys.exit(main())
