import sys

from chahan.cli import main

sys.exit(main())
