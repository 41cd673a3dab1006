"""Why an MF4 (ASAM MDF 4) file cannot be opened, from its block links alone.

An MDF 4 file is a tree of blocks (``##HD`` header -> ``##DG`` data groups -> ``##CG`` channel
groups -> ``##CN`` channels) linked by absolute file offsets. Loggers and python-can's
``MF4Writer`` write the data blocks first and the channel layout when the file is closed, at
its end: a file cut short keeps (part of) its data but loses the layout that says how to read
the records. Then nothing can be read, and this module says so precisely instead of repeating
the library's "seek" error.
"""
from __future__ import annotations

import struct
from pathlib import Path

ID_SIZE = 64  # the identification block before ##HD (MDF 4.x, section 5.3 of the standard)
HEADER = 24  # id (4), reserved (4), length (8), link count (8)


def _block(raw: bytes, at: int) -> tuple[bytes, list[int]] | None:
    """(block id, links) of the block at offset ``at``, or None if it is not all in ``raw``."""
    if at + HEADER > len(raw):
        return None
    bid = raw[at: at + 4]
    length, n_links = struct.unpack_from("<QQ", raw, at + 8)
    if not bid.startswith(b"##") or at + length > len(raw) or n_links > 1 << 16:
        return None
    return bid, list(struct.unpack_from(f"<{n_links}Q", raw, at + HEADER))


def unreadable_reason(path: Path) -> str | None:
    """A sentence on what is missing when block links of ``path`` lead past its end or to
    something that is not a block; None if every link from the header is intact (then the
    reason is elsewhere)."""
    raw = Path(path).read_bytes()
    if not raw.startswith(b"MDF "):
        return None
    size = len(raw)
    if _block(raw, ID_SIZE) is None:
        return f"the header block at byte {ID_SIZE} is cut (the file ends at byte {size})"
    seen, todo = {ID_SIZE}, [ID_SIZE]
    while todo:  # breadth first from ##HD: the layout blocks come before the data they describe
        at = todo.pop(0)
        bid, links = _block(raw, at)
        for to in links:
            if not to or to in seen:
                continue
            if _block(raw, to) is None:
                if to + HEADER > size or to + struct.unpack_from("<Q", raw, to + 8)[0] > size:
                    return (f"the {bid.decode(errors='replace')} block at byte {at} links to byte {to}, past the "
                            f"end of the file (byte {size}): MDF 4 writers store the channel layout after the data, "
                            "so a cut file keeps records without the description needed to read them")
                return f"the {bid.decode(errors='replace')} block at byte {at} links to byte {to}, which holds no block"
            seen.add(to)
            todo.append(to)
    return None
