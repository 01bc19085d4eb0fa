"""The bundled mission files (``dngvf run sitl_8vtol`` finds ``sitl_8vtol.toml`` here)."""

from pathlib import Path

MISSIONS_DIR = Path(__file__).resolve().parent
PLANS_DIR = MISSIONS_DIR / "plans"  # surfaces planned ahead by ``dngvf plan``, flown by name
