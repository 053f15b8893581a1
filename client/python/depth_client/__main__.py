"""python3 -m depth_client: see depth_client.cli."""
import sys

from depth_client.cli import main

sys.exit(main())
