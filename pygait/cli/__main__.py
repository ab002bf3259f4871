import sys

from pygait.cli import main

sys.exit(main())
