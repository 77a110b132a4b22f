"""ooc_ray: `ooc-shade render --shard I/N` and `ooc-shade merge` on a Ray cluster (docs/cluster.md).

    python3 -m ooc_ray render ARCHIVE --shards N -o OUT.exr

Ray is optional (`pip install ray`); nothing else of ooc needs it.
"""
from .archive import ArchiveError, read_manifest, views
from .driver import Frame, Options, RunFailed, frames_of, render, render_shard

__all__ = ["ArchiveError", "Frame", "Options", "RunFailed", "frames_of", "read_manifest", "render",
           "render_shard", "views"]
