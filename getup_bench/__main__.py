import sys

from getup_bench.cli import main

sys.exit(main())
