"""Reading a user's text file (a robot or a study YAML file) with one-line errors that name the file."""

from __future__ import annotations

from pathlib import Path

__all__ = ["read_text"]


def read_text(path: Path, folder_message: str, unreadable_message: str, error: type[Exception]) -> str:
    """The text of ``path``; ``error(f"{path}: {folder_message}")`` for a folder and
    ``error(f"{path}: {unreadable_message} (<the OS error's kind>)")`` when it cannot be read or decoded."""
    if path.is_dir():
        raise error(f"{path}: {folder_message}")
    try:
        return path.read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise error(f"{path}: {unreadable_message} ({type(exc).__name__})") from None
