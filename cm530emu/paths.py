"""Where the cm530 build is in a checkout (firmware/.pio/build/cm530)."""
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "firmware" / ".pio" / "build" / "cm530"


def cm530_bin() -> Path:
    return BUILD / "firmware.bin"


def cm530_elf(image: Path | None = None) -> Path:
    """The ELF beside an image: used for symbol addresses only (budgets, stack), never executed."""
    return (image.parent if image else BUILD) / "firmware.elf"
