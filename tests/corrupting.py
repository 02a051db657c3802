"""Test helper: damage a file the way a bad disk or transfer would."""

from pathlib import Path


def flip_middle_byte(path: Path) -> None:
    """Invert the bits of the byte in the middle of ``path`` (same size, different sha256)."""
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
