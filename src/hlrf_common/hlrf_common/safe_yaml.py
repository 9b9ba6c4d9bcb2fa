"""Reading the YAML files a node or tool is given (a mounting file, a calibration table, a bag's
metadata, a parameter file) as untrusted input: bounded in size and in what the parser may
build, with errors that quote at most one short line. Pure: no rclpy.

* :func:`read_bounded` reads at most ``max_bytes`` (a 200 MB file is refused after reading
  that much, not parsed), as UTF-8 (binary content is refused, naming the first bad byte);
* :func:`load` parses with a safe loader that refuses aliases and anchors: a 482-byte "billion
  laughs" alias bomb otherwise grows to gigabytes. Plain configuration never needs them;
* :func:`short` cuts any text to one line of at most ``limit`` characters for messages.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

MAX_BYTES = 1 << 20  # 1 MiB: a mounting file is ~1 KB, a calibration table ~50 KB


class YamlInputError(ValueError):
    """The file cannot be used; the message names why in one line."""


def short(text, limit: int = 120) -> str:
    """``text`` as one line of at most ``limit`` characters (for error messages)."""
    s = " ".join(str(text).split())
    return s if len(s) <= limit else s[: limit - 3] + "..."


def read_bounded(path, max_bytes: int = MAX_BYTES) -> str:
    """The text of ``path`` (UTF-8); YamlInputError when it is larger than ``max_bytes``, not
    text, or unreadable."""
    p = Path(path)
    try:
        if not stat.S_ISREG(os.stat(p).st_mode):  # a FIFO or a device would block or not end
            raise YamlInputError(f"{p}: not a regular file")
        with p.open("rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise YamlInputError(f"{p}: cannot read: {e.strerror or e}") from None
    if len(data) > max_bytes:
        raise YamlInputError(f"{p}: larger than {max_bytes} bytes (refused unread)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise YamlInputError(
            f"{p}: not UTF-8 text (byte {e.start} is 0x{data[e.start]:02x})"
        ) from None


def _loader():
    import yaml

    class NoAliasLoader(yaml.SafeLoader):
        """SafeLoader without aliases (and so without alias bombs)."""

        def compose_node(self, parent, index):
            if self.check_event(yaml.AliasEvent):
                ev = self.peek_event()
                line = ev.start_mark.line + 1
                raise YamlInputError(
                    f"aliases are not allowed (line {line}: *{short(ev.anchor, 40)})"
                )
            return super().compose_node(parent, index)

    return NoAliasLoader


def load(text: str, what: str = "YAML"):
    """The document in ``text``; YamlInputError (one line) when it is not valid YAML or uses
    aliases."""
    import yaml

    try:
        return yaml.load(text, Loader=_loader())  # noqa: S506 - a SafeLoader subclass
    except YamlInputError as e:
        raise YamlInputError(f"{what}: {e}") from None
    except yaml.MarkedYAMLError as e:
        where = (
            f" (line {e.problem_mark.line + 1}, column {e.problem_mark.column + 1})"
            if (e.problem_mark is not None)
            else ""
        )
        raise YamlInputError(
            f"{what}: not valid YAML: {short(e.problem or e, 80)}{where}"
        ) from None
    except yaml.YAMLError as e:
        raise YamlInputError(f"{what}: not valid YAML: {short(e, 80)}") from None
    except RecursionError:
        raise YamlInputError(f"{what}: nested too deeply") from None


def has_aliases(text: str) -> bool:
    """Whether ``text`` uses anchors or aliases (libyaml's scanner, for large files that are
    then parsed with the C loader)."""
    import yaml

    loader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        for tok in yaml.scan(text, Loader=loader):
            if isinstance(tok, (yaml.AliasToken, yaml.AnchorToken)):
                return True
    except yaml.YAMLError:
        return False  # the parse that follows reports it
    return False


def load_file(path, max_bytes: int = MAX_BYTES):
    """:func:`read_bounded` then :func:`load`, errors naming the file."""
    return load(read_bounded(path, max_bytes), str(path))
