"""Reading a user's files: a YAML file (a regular file of bounded size, each key once,
bounded nesting) or an image (:func:`read_user_image`). Every problem is a one-line
:class:`~formation.errors.UserError` naming the file (and the line), never a traceback
and never a hang.

Why each rule (issue 22, items 8 and 10):

- Only a regular file is read: ``/dev/zero``, ``/dev/urandom`` or a FIFO made readers
  hang or grow without end. It is not even opened otherwise.
- At most :data:`MAX_BYTES`: scenario files are a few kB; 1 MiB parses in well under a
  second with PyYAML's pure-Python loader.
- A key given twice in one mapping is an error: PyYAML keeps the last, yaml-cpp (the
  robot) the first, so ``limits: {v_max: 0.5, v_max: 9.0}`` meant two different things.
- Nesting deeper than Python's recursion allows is an error, not a RecursionError. The
  pure-Python loader is used on purpose: libyaml's C composer recurses in C, where deep
  nesting would crash the process instead of raising.
"""

from __future__ import annotations

import os
import re
import stat
import tempfile

import yaml

from formation.errors import UserError

#: [B] largest YAML file read
MAX_BYTES = 1 << 20


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def check_regular_file(path) -> None:
    """UserError unless `path` is a regular file: readers such as cv2.imread wait on a
    FIFO forever, so nothing else is handed to them."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise UserError(f"{path}: {'no such file' if isinstance(exc, FileNotFoundError) else exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise UserError(f"{path}: is {_kind(st.st_mode)}, not a regular file")


def read_user_text(path, max_bytes: int = MAX_BYTES) -> str:
    """The text of `path`: a regular UTF-8 file of at most `max_bytes`."""
    try:
        st = os.stat(path)
    except OSError as exc:
        raise UserError(f"{path}: {'no such file' if isinstance(exc, FileNotFoundError) else exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise UserError(f"{path}: is {_kind(st.st_mode)}, not a regular file")
    if st.st_size > max_bytes:
        raise UserError(f"{path}: larger than {max_bytes} bytes (the limit for this file)")
    try:
        # O_NONBLOCK: a FIFO swapped in since the stat does not block the open.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror}") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):
            raise UserError(f"{path}: not a regular file")
        data = fh.read(max_bytes + 1)
    if len(data) > max_bytes:
        raise UserError(f"{path}: larger than {max_bytes} bytes (the limit for this file)")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise UserError(f"{path}: not UTF-8 text (byte {exc.start})") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (merge keys ``<<`` aside:
    overriding a merged key is what they are for)."""

    def construct_mapping(self, node, deep=False):
        if isinstance(node, yaml.MappingNode):
            first = {}
            for key_node, _ in node.value:
                if key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    raise yaml.constructor.ConstructorError(
                        None, None, "a key must be a plain value, not a list or mapping",
                        key_node.start_mark) from None
                if key in first:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"key {key!r} given twice (first on line {first[key] + 1})",
                        key_node.start_mark)
                first[key] = key_node.start_mark.line
        return super().construct_mapping(node, deep=deep)


def load_yaml(text: str, file: str):
    """The YAML document in `text` (from `file`, for messages)."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 (a SafeLoader)
    except RecursionError:
        raise UserError(f"{file}: nested too deeply (lists or mappings inside each other "
                        "hundreds of levels deep)") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise UserError(f"{file}: {where}invalid YAML: {problem}") from None


def load_yaml_file(path, max_bytes: int = MAX_BYTES):
    """read_user_text() then load_yaml()."""
    return load_yaml(read_user_text(path, max_bytes), str(path))


#: OpenCV's log prefix, e.g. ``[ WARN:0@0.033] global grfmt_png.cpp:855 read_chunk``
_CV_LOG_PREFIX = re.compile(r"^\[\s*\w+:\d+@[\d.]+\]\s+(global\s+)?\S+:\d+\s+(\w+\s+)?")


def read_user_image(path, flags=None):
    """The image at `path` as cv2.imread reads it (BGR by default), or a one-line
    UserError. OpenCV's and the codecs' own messages (``[ WARN:0@0.03] global
    grfmt_png.cpp:855 ...``, libjpeg's ``Premature end of JPEG file``) are kept off the
    terminal: a file that does not decode gives only our error, with the decoder's reason
    in it; one that decodes with a complaint gives a ``formation: warning:`` line."""
    import sys  # noqa: PLC0415

    import cv2  # noqa: PLC0415
    import numpy as np  # noqa: PLC0415

    check_regular_file(path)  # a FIFO would block the read for ever
    try:
        data = np.fromfile(path, np.uint8)
    except OSError as exc:
        raise UserError(f"{path}: cannot read: {exc.strerror or exc}") from None
    flags = cv2.IMREAD_COLOR if flags is None else flags
    sys.stderr.flush()
    saved, level = os.dup(2), cv2.utils.logging.getLogLevel()
    with tempfile.TemporaryFile() as log:
        os.dup2(log.fileno(), 2)   # the codecs write to fd 2 themselves, past OpenCV's logger
        try:
            cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_WARNING)
            img = cv2.imdecode(data, flags) if data.size else None
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            cv2.utils.logging.setLogLevel(level)
        log.seek(0)
        said = [_CV_LOG_PREFIX.sub("", ln).strip() for ln in log.read().decode("utf-8", "replace").splitlines()]
    said = "; ".join(x for x in said if x)
    if img is None:
        what = "an empty file" if not data.size else "not an image OpenCV can decode (PNG, JPEG, BMP, TIFF, ...)"
        raise UserError(f"{path}: {what}" + (f": {said}" if said else ""))
    if said:
        print(f"formation: warning: {path}: {said}", file=sys.stderr)
    return img
