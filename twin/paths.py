"""Where the project's own data lives (assets/ beside the package, in the repository)."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
ASSETS_DIR = REPO_ROOT / "assets"
MJCF_DIR = ASSETS_DIR / "mjcf"
