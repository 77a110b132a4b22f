// Reading chunks back from the archive that ooc-prep is still writing: the light
// chunk trees for PARTITIONMATRIX and the light blocks, and the geometry chunks for the
// wavefront VPL tracer and the view's primary rays, come back from the payloads already
// streamed out by CREATEANDSTREAMOUTCHUNK instead of staying in memory (so prep's memory does
// not grow with the scene). The file is ArchiveWriter's temporary file (its pages are usually
// still in the page cache), or the finished archive `ooc-prep view` appends to.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/prep/geometry/chunk_tracer.h"

namespace ooc::prep {

class WrittenChunkReader {
 public:
  // Opens `path` (ArchiveWriter::temp_path()) read-only. Throws Error(kWriteFailure) when it
  // cannot be opened (the file is prep's own output, so a failure is an output problem).
  explicit WrittenChunkReader(const std::filesystem::path& path);
  WrittenChunkReader(const WrittenChunkReader&) = delete;
  WrittenChunkReader& operator=(const WrittenChunkReader&) = delete;
  ~WrittenChunkReader();

  // Reads the payload of a chunk written through this file's ArchiveWriter (`entry` is the
  // value AddChunk returned) and checks its checksum. Thread-safe (pread). Throws
  // Error(kBadInput) "<path>: chunk <id> (<kind>) at byte offset <off>: ..." on a short read
  // or a checksum mismatch (the file changed under prep).
  std::vector<std::byte> Read(const ChunkEntry& entry) const;
  // The first min(n, payload bytes) bytes of the payload, not checksummed (a header whose
  // reader validates the whole payload later). Throws as Read for a short read.
  std::vector<std::byte> ReadPrefix(const ChunkEntry& entry, std::size_t n) const;

  // "<path>: chunk <id> (<kind>) at byte offset <off>", the `where` of the decoders.
  std::string Where(const ChunkEntry& entry) const;

 private:
  std::filesystem::path path_;
  int fd_ = -1;
};

// The geometry chunks already written, for the wavefront VPL tracer's passes: Load decodes
// (and validates) chunk c's payload, entries[c] being what AddChunk returned for it. `reader`
// must outlive the source.
class WrittenGeometryChunks final : public GeometryChunkSource {
 public:
  WrittenGeometryChunks(const WrittenChunkReader& reader, std::vector<ChunkEntry> entries)
      : reader_(reader), entries_(std::move(entries)) {}
  std::size_t chunk_count() const override { return entries_.size(); }
  Bounds3 ChunkBounds(std::size_t c) const override { return entries_[c].bounds; }
  GeometryChunk Load(std::size_t c) const override;
  // The payload read plus the decoded chunk: twice the largest payload.
  std::uint64_t LoadBytes() const override;

 private:
  const WrittenChunkReader& reader_;
  std::vector<ChunkEntry> entries_;
};

}  // namespace ooc::prep
