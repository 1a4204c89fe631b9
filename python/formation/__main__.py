import sys

from formation.cli import main

sys.exit(main())
