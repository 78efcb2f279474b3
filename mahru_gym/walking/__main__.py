import sys

from mahru_gym.walking.cli import main

sys.exit(main())
