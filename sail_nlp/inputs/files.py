"""Reading the files a user gives: TOML problem files, JSON trajectories, text.

Reading is here (the lowest layer, so any parser may use it); writing is only in
:mod:`sail_nlp.app.io`. A missing, unreadable or malformed file is an :class:`InputError`.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib  # type: ignore[no-redef]

from sail_nlp.inputs.errors import InputError


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Read a TOML file; a missing or malformed file is an :class:`InputError`."""
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(str(p), "", "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(str(p), "", f"not valid TOML ({exc})") from None
    except OSError as exc:
        raise InputError(str(p), "", f"cannot be read ({exc.strerror})") from None


def read_json(path: str | os.PathLike[str]) -> Any:
    """Read a JSON file; a missing or malformed file is an :class:`InputError`."""
    p = Path(path)
    try:
        with p.open("r", encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise InputError(str(p), "", "file not found") from None
    except json.JSONDecodeError as exc:
        raise InputError(str(p), "", f"not valid JSON ({exc})") from None
    except OSError as exc:
        raise InputError(str(p), "", f"cannot be read ({exc.strerror})") from None


def read_text(path: str | os.PathLike[str]) -> str:
    """Read a UTF-8 text file; a missing or unreadable file is an :class:`InputError`."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(str(p), "", "file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(str(p), "", f"cannot be read ({exc})") from None
