import sys

from hddl.cli import main

sys.exit(main())
