"""Suite-wide test settings: headless pygame, and no writes to the user's home cache."""

import os
import tempfile

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
# Fuzzy lookup tables are cached on disk; keep the suite's copy out of ~/.cache.
os.environ.setdefault("DMARM_GYM_CACHE", tempfile.mkdtemp(prefix="dmarm-gym-test-cache-"))
