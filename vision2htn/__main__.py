import sys

from vision2htn.cli import main

sys.exit(main())
