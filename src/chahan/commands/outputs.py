"""Every file or folder a command will write, checked before the first step (issue 22).

A run that fails at its end because ``--json`` points into a folder that is not there loses
the run; so each command checks its outputs first and refuses with one line (UserError,
exit 2) naming the option, the path and what is allowed. The checks write a probe file in
the target folder and remove it: that catches what ``os.access`` misses for root (read-only
file systems, /sys, /proc).
"""

from __future__ import annotations

import errno
import os
import tempfile
from pathlib import Path

from chahan.errors import UserError

__all__ = ["output_file", "output_folder", "video_file", "distinct"]


def _probe(folder: Path, option: str, shown: Path) -> None:
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".chahan-probe-"):
            pass
    except OSError as err:
        # /proc answers "No such file or directory" for a folder that is there: say what it means.
        reason = "it takes no new files" if err.errno == errno.ENOENT and folder.is_dir() else err.strerror
        raise UserError(f"{option} '{shown}': cannot write in folder '{folder}' ({reason})") from None


def _parent_folder(p: Path, option: str) -> Path:
    parent = p.parent
    if not parent.exists():
        raise UserError(f"{option} '{p}': folder '{parent}' does not exist; make it first or give another path")
    if not parent.is_dir():
        raise UserError(f"{option} '{p}': '{parent}' is a file, not a folder")
    return parent


def output_file(path: str | os.PathLike, option: str, suffix: str | None = None) -> Path:
    """A file a command will write: its folder exists and takes files, it is not a folder, and
    it ends in ``suffix`` (e.g. ``.npz``, which numpy would otherwise append silently)."""
    p = Path(path)
    if suffix is not None and p.suffix.lower() != suffix:
        raise UserError(f"{option} '{p}': give a file name ending in {suffix}")
    if p.is_dir():
        example = p / ("out" + (suffix or p.suffix or ".json"))  # record's .csv, calibrate's .toml
        raise UserError(f"{option} '{p}' is a folder; give a file name (e.g. '{example}')")
    parent = _parent_folder(p, option)
    if p.exists() and not os.access(p, os.W_OK):
        raise UserError(f"{option} '{p}': the file exists and is read-only")
    _probe(parent, option, p)
    return p


def output_folder(path: str | os.PathLike, option: str) -> Path:
    """A folder a command will write files into: an existing folder that takes files, or a new
    one whose parent does (made by the command when the run starts)."""
    p = Path(path)
    if p.exists():
        if not p.is_dir():
            raise UserError(f"{option} '{p}' is a file; give a folder")
        _probe(p, option, p)
        return p
    _probe(_parent_folder(p, option), option, p)
    return p


def video_file(path: str | os.PathLike, option: str) -> Path:
    """An .mp4 the encoder will write: as :func:`output_file`, and ffmpeg is there to write it."""
    p = output_file(path, option, ".mp4")
    try:
        import imageio_ffmpeg

        imageio_ffmpeg.get_ffmpeg_exe()
    except (ImportError, RuntimeError) as err:
        raise UserError(f"{option} '{p}': no video encoder ({str(err).splitlines()[0] if str(err) else err!r}); "
                        "pip install imageio-ffmpeg, or give a folder for PNG frames") from None
    return p


def distinct(*outputs: tuple[str, Path | None]) -> None:
    """Refuse two options naming the same file (the second would overwrite the first);
    ``outputs``: (option, path or None) pairs."""
    seen: dict[Path, str] = {}
    for option, p in outputs:
        if p is None:
            continue
        key = p.resolve()
        if key in seen:
            raise UserError(f"{seen[key]} and {option} both name '{p}'; give each its own file")
        seen[key] = option
