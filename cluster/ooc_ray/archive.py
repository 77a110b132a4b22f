"""The archive's manifest, read without the C++ tools: the views a sequence renders and the graph
files that go with them (docs/format.md, sections 1.1, 1.3 and 1.8).

Only the 64-byte header, the index and the manifest chunk are read, and nothing is checksummed:
this is for listing frames and shipping files. `ooc-shade render` reads and verifies everything
it uses.
"""
import json
import os
import struct

MAGIC = b"OOCARCH\0"
HEADER_BYTES = 64
ENTRY_BYTES = 72
KIND_MANIFEST = 1
ADDRESS_MASK = (1 << 56) - 1


class ArchiveError(Exception):
    """The file is no archive this reader understands; the message names it."""


def read_manifest(path):
    """The manifest of the archive at `path` as a dict. Raises ArchiveError naming the file."""
    with open(path, "rb") as f:
        header = f.read(HEADER_BYTES)
        if len(header) < HEADER_BYTES or header[:8] != MAGIC:
            raise ArchiveError(f"{path}: not an ooc archive (no OOCARCH header)")
        major, _minor, count = struct.unpack_from("<HHI", header, 8)
        if major != 1:
            raise ArchiveError(f"{path}: archive format major version {major}, this reader knows 1")
        file_bytes, index_offset = struct.unpack_from("<QQ", header, 32)
        size = os.fstat(f.fileno()).st_size
        if size != file_bytes or index_offset + ENTRY_BYTES * count != file_bytes:
            raise ArchiveError(f"{path}: {size} bytes, but its header says {file_bytes} (truncated or damaged)")
        f.seek(index_offset)
        index = f.read(ENTRY_BYTES * count)
        for i in range(count):
            kind, _flags, chunk_id, descriptor, payload_bytes = struct.unpack_from("<IIQQQ", index, ENTRY_BYTES * i)
            if kind == KIND_MANIFEST and chunk_id == 0:
                f.seek((descriptor & ADDRESS_MASK) + HEADER_BYTES)
                text = f.read(payload_bytes)
                try:
                    return json.loads(text.decode("utf-8"))
                except (UnicodeDecodeError, ValueError) as e:
                    raise ArchiveError(f"{path}: the manifest is not JSON: {e}") from e
    raise ArchiveError(f"{path}: no manifest chunk")


def views(path):
    """[(name, graph_file path)] of the archive's views, in manifest order. The graph file is
    the manifest's, relative to the archive's folder (None where the manifest names none)."""
    folder = os.path.dirname(os.path.abspath(path))
    out = []
    for v in read_manifest(path).get("views", []):
        graph = v.get("graph_file")
        out.append((v["name"], os.path.join(folder, graph) if graph else None))
    return out
