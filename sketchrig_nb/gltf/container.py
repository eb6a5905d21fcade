"""A glTF file as read: its JSON (plain dicts, every field checked where it is used) and its buffers' bytes.

``.glb`` chunks and buffer lengths are checked against the bytes the file
holds, so a truncated or damaged file says so; buffer URIs are ``data:`` or
files in the model's folder, nothing else.
"""
from __future__ import annotations

import base64
import binascii
import struct
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

from ..io.reading import (
    MAX_JSON_BYTES,
    FileFormatError,
    inside_folder,
    parse_json,
    read_regular_file,
)

__all__ = ["GltfFile", "read_gltf_file"]

_GLB_MAGIC, _JSON_CHUNK, _BIN_CHUNK = b"glTF", 0x4E4F534A, 0x004E4942
_DAMAGED = "the file is truncated or damaged"


@dataclass
class GltfFile:
    """A glTF document and its buffers, with checked access to its fields.

    Attributes
    ----------
    path : Path
    document : dict
        The JSON, as parsed.
    buffers : list of bytes
        Each buffer's bytes, exactly its ``byteLength`` long.
    """

    path: Path
    document: dict
    buffers: list = field(default_factory=list)
    _lists: dict = field(default_factory=dict, repr=False)

    def fail(self, message: str) -> FileFormatError:
        """A FileFormatError naming the file."""
        return FileFormatError(f"{self.path}: {message}")

    def items(self, key: str) -> list:
        """The top-level list ``key`` (``"accessors"``, ...), each entry a JSON object; [] when absent."""
        if key not in self._lists:                     # checked once: the document is never changed
            value = self.document.get(key, [])
            if not isinstance(value, list) or not all(isinstance(item, dict) for item in value):
                raise self.fail(f"{key!r} must be a list of JSON objects, got {_short(value)}")
            self._lists[key] = value
        return self._lists[key]

    def entry(self, key: str, index, what: str) -> dict:
        """Entry ``index`` of the top-level list ``key``, the index checked (``what`` names who asks)."""
        listed = self.items(key)
        singular = key[:-1]
        if isinstance(index, bool) or not isinstance(index, int):
            raise self.fail(f"{what} must be an integer index into {key}, got {_short(index)}")
        if not 0 <= index < len(listed):
            raise self.fail(f"{singular} {index} does not exist ({what}): the file has {len(listed)} {key}")
        return listed[index]

    def index(self, value, count: int, what: str) -> int:
        """``value`` as an index into ``count`` items: an integer (never a float or a bool) in range."""
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(f"{what} must be an integer index, got {_short(value)}")
        if not 0 <= value < count:
            raise self.fail(f"{what} is {value}, but the file has {count} of them")
        return value

    def whole(self, container: dict, key: str, what: str, default=None, minimum: int = 0) -> int:
        """``container[key]`` as an integer >= ``minimum`` (``default`` when absent and one is given)."""
        value = container.get(key, default)
        if value is None or isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            raise self.fail(f"{what} must be an integer >= {minimum}, got {_short(value)}")
        return value

    def numbers(self, container: dict, key: str, length: int, what: str):
        """``container[key]`` as ``length`` finite numbers (a list of floats), or None when absent."""
        value = container.get(key)
        if value is None:
            return None
        good = isinstance(value, list) and len(value) == length and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) < float("inf") for v in value)
        if not good:
            raise self.fail(f"{what} must be {length} finite numbers, got {_short(value)}")
        return [float(v) for v in value]

    def mapping(self, container: dict, key: str, what: str) -> dict:
        """``container[key]`` as a JSON object ({} when absent)."""
        value = container.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(f"{what} must be a JSON object, got {_short(value)}")
        return value


def _short(value) -> str:
    """A short description of a JSON value for messages."""
    text = repr(value)
    return f"{type(value).__name__} {text[:60]}{'...' if len(text) > 60 else ''}"


def read_gltf_file(path) -> GltfFile:
    """Read a ``.glb`` or ``.gltf``: its JSON and every buffer, checked against the bytes there are.

    Raises
    ------
    FileNotFoundError
        No file there.
    FileFormatError
        Not a regular file or too large; not glTF; a chunk or buffer that
        declares more bytes than the file holds (truncated or damaged); a
        buffer URI that is absolute, of another scheme, or leaves the folder.
    """
    path = Path(path)
    data = read_regular_file(path, what="a glTF file")
    if data[:4] == _GLB_MAGIC:
        text, binary = _glb_chunks(data, path)
    else:
        if len(data) > MAX_JSON_BYTES:
            raise FileFormatError(f"{path} holds {len(data)} bytes of JSON, more than the {MAX_JSON_BYTES} read")
        text, binary = data, None
    document = parse_json(text, path)
    if not isinstance(document, dict):
        raise FileFormatError(f"{path} is not a glTF file: its JSON is a {type(document).__name__}, not an object")
    gltf = GltfFile(path, document)
    asset = gltf.mapping(document, "asset", "'asset'")
    if not str(asset.get("version", "")).startswith("2"):
        raise gltf.fail(f"asset.version is {_short(asset.get('version'))}; only glTF 2.0 files are read")
    gltf.buffers = [_buffer(gltf, k, buffer, binary) for k, buffer in enumerate(gltf.items("buffers"))]
    return gltf


def _glb_chunks(data: bytes, path: Path) -> tuple:
    """(JSON chunk bytes, BIN chunk bytes or None) of a binary glTF, every length checked."""
    if len(data) < 20:
        raise FileFormatError(f"{path}: {_DAMAGED}: a .glb needs a 12-byte header and a chunk, it holds {len(data)}")
    _, version, length = struct.unpack_from("<4sII", data, 0)
    if version != 2:
        raise FileFormatError(f"{path} is binary glTF version {version}; only version 2 is read")
    if length != len(data):
        raise FileFormatError(f"{path}: {_DAMAGED}: its header declares {length} bytes, it holds {len(data)}")
    chunks, offset = [], 12
    while offset < len(data):
        if offset + 8 > len(data):
            raise FileFormatError(f"{path}: {_DAMAGED}: a chunk header is cut off at byte {offset}")
        size, kind = struct.unpack_from("<II", data, offset)
        if offset + 8 + size > len(data):
            raise FileFormatError(f"{path}: {_DAMAGED}: chunk {len(chunks)} declares {size} bytes at byte "
                                  f"{offset + 8}, past the file's {len(data)}")
        chunks.append((kind, data[offset + 8:offset + 8 + size]))
        offset += 8 + size
    if chunks[0][0] != _JSON_CHUNK:
        raise FileFormatError(f"{path}: {_DAMAGED}: its first chunk is not JSON")
    if len(chunks[0][1]) > MAX_JSON_BYTES:
        raise FileFormatError(f"{path}: its JSON chunk holds {len(chunks[0][1])} bytes, more than {MAX_JSON_BYTES}")
    binary = chunks[1][1] if len(chunks) > 1 and chunks[1][0] == _BIN_CHUNK else None
    return chunks[0][1], binary


def _buffer(gltf: GltfFile, index: int, buffer: dict, binary) -> bytes:
    """Buffer ``index``'s bytes: the GLB's BIN chunk, a data: URI, or a file in the model's folder."""
    what = f"buffer {index}"
    length = gltf.whole(buffer, "byteLength", f"{what}'s byteLength")
    uri = buffer.get("uri")
    if uri is None:
        if index != 0 or binary is None:
            raise gltf.fail(f"{what} has no uri, and only buffer 0 of a .glb with a BIN chunk may do without")
        data = binary
    elif not isinstance(uri, str):
        raise gltf.fail(f"{what}'s uri must be a string, got {_short(uri)}")
    elif uri.startswith("data:"):
        data = _data_uri(gltf, uri, what)
    else:
        data = read_regular_file(_local_file(gltf, uri, what), what=f"{what} of {gltf.path}")
    if len(data) < length:
        raise gltf.fail(f"{_DAMAGED}: {what} declares {length} bytes, but only {len(data)} are there")
    return data[:length]


def _data_uri(gltf: GltfFile, uri: str, what: str) -> bytes:
    header, comma, payload = uri.partition(",")
    if not comma or not header.endswith(";base64"):
        raise gltf.fail(f"{what}'s data: URI must be base64 ('data:...;base64,...'), got {uri[:40]!r}")
    try:
        return base64.b64decode(payload, validate=True)
    except (binascii.Error, ValueError):
        raise gltf.fail(f"{_DAMAGED}: {what}'s data: URI is not valid base64") from None


def _local_file(gltf: GltfFile, uri: str, what: str) -> Path:
    """The file a relative buffer URI names, refused when absolute, of another scheme, or outside the folder."""
    described = f"{what} names {uri[:80]!r}"
    if ":" in uri.split("/")[0] or uri.startswith(("/", "\\")) or Path(uri).is_absolute():
        raise gltf.fail(f"{described}; only data: URIs and files beside the model are read, "
                        f"not absolute paths or other schemes")
    name = urllib.parse.unquote(uri.split("?", 1)[0].split("#", 1)[0])
    try:
        target = inside_folder(gltf.path.parent, name, gltf.path, what)
    except FileFormatError:
        raise gltf.fail(f"{described}, which is outside the model's folder {gltf.path.parent.resolve()}; "
                        f"only files in that folder are read") from None
    if not target.is_file():
        raise gltf.fail(f"{described}, which does not exist beside the model")
    return target
