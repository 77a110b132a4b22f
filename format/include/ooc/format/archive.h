// The archive container (the paper's "Data Layout of Chunks/Blocks"): a file header, 4 KiB-aligned
// chunks that each carry a 64-byte chunk header and a checksum, and an index at the end for
// random access. docs/format.md specifies every byte; this header is its C++ face.
//
//   offset 0       ArchiveHeader (64 B), zero padding
//   4096 - 64      ChunkHeader of chunk 0 (64 B), immediately followed by
//   4096           payload of chunk 0, zero padding
//   k*4096 - 64    ChunkHeader of chunk 1, payload of chunk 1 at k*4096, ...
//   index_offset   ChunkEntry[index_entry_count] (72 B each), 4 KiB-aligned, the file's end
//
// Each payload starts on a 4 KiB boundary so the shading I/O thread can read it with O_DIRECT
// or io_uring straight into an aligned buffer (and the payload's 256-aligned arrays stay
// aligned in that buffer); the chunk header sits in the 64 bytes just before it, so a read
// of [payload_offset - 4096, ...) brings header and payload in one aligned request. The
// chunk's 64-bit descriptor (descriptor.h, the paper's) addresses its header.
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <set>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "ooc/format/bounds.h"
#include "ooc/format/descriptor.h"

namespace ooc {

// What a chunk's payload holds. Values are on disk: never renumber. Readers accept kinds they
// do not know (a newer minor version may add kinds) and report them as "kind_<n>".
enum class ChunkKind : std::uint32_t {
  kManifest = 1,           // JSON text: scene info, counts, views (docs/format.md "Manifest")
  kMaterials = 2,          // layout::Material[] (chunks.h EncodeMaterials)
  kGeometry = 3,           // a geometry chunk: SBVH + triangles (chunks.h EncodeGeometryChunk)
  kLights = 4,             // a light-tree chunk: VPL kd-tree SoA (chunks.h EncodeLightTree)
  kTopLevelBvh = 5,        // HLBVH over the geometry chunks
  kTopLevelLightTree = 6,  // kd-tree over the light chunks
  kView = 7,               // one view's surface samples, sample tree and submatrices
  kMeshBlock = 8,          // a mesh block of PACKCHUNKINTOBLOCK
  kLightBlock = 9,         // a light block of PACKCHUNKINTOBLOCK
  kTexture = 10,           // one decoded texture image (texture_chunk.h, format 1.3)
  kMaterialTextures = 11,  // the table binding textures to materials (texture_chunk.h, format 1.3)
  kShading = 12,           // a geometry chunk's per-triangle shading attributes (shading_chunk.h, format 1.4)
};
// "manifest", "materials", "geometry", "lights", "top_level_bvh", "top_level_light_tree",
// "view", "mesh_block", "light_block", "texture", "material_textures", "shading"; "kind_<n>" for
// a value this build does not know.
std::string ChunkKindName(ChunkKind kind);
// True for the kinds listed above.
bool IsKnownChunkKind(ChunkKind kind);

// Format version of this build. A reader accepts any minor version of its major version
// (minor versions only add: kinds, optional flags, required flags that older readers then
// refuse by name) and rejects a newer major version.
inline constexpr std::uint16_t kArchiveVersionMajor = 1;
// 1.2 adds the optional leaf_bounce array of light-tree payloads (layout::kLightTreeLeafBounce),
// which older readers skip. 1.3 adds the texture kinds (kTexture, kMaterialTextures) and the
// view chunk's per-sample texture colours (required feature bit 1). 1.4 adds the shading chunks
// (kShading), views appended to a finished archive (ArchiveWriter::OpenForAppend; bytes after the
// header's file_bytes are an append in progress, which 1.4 readers ignore) and required bit 2.
// 1.5 adds the compact light blocks (layout::kLightTreeCompact) and required bit 3.
inline constexpr std::uint16_t kArchiveVersionMinor = 5;
// The first minor version whose readers ignore bytes after file_bytes (an append in progress or
// an interrupted one); a header of an older minor version with trailing bytes is rejected.
inline constexpr std::uint16_t kArchiveAppendMinor = 4;
// Feature flags. Required flags name features a reader must understand to read the file at
// all: a set bit this build does not know is rejected (kUnsupported). Optional flags name
// features a reader may ignore. Format 1.0 defines no flag of either kind; 1.1 defines:
//   bit 0 kFeatureViewOmittedFields: a view chunk's sample array leaves out fields (its
//   omitted_fields word, view_chunk.h), so a 1.0 reader would mis-size it.
// 1.3 defines:
//   bit 1 kFeatureViewTextureColor: a view chunk carries the per-sample texture colour array
//   (its sample_arrays word, view_chunk.h), which a 1.2 reader would take for trailing bytes.
// 1.4 defines:
//   bit 2 kFeatureViewBlockFirst: a view's light and mesh blocks start at the manifest's
//   "light_block_first" / "mesh_block_first" ids instead of 0 (a view added to a finished
//   archive), so an older reader, which would render that view from another view's blocks,
//   refuses the file instead.
// 1.5 defines:
//   bit 3 kFeatureCompactLightBlocks: light blocks in the compact layout (docs/format.md
//   §1.9.1), whose arrays an older reader would misread.
inline constexpr std::uint64_t kFeatureViewOmittedFields = std::uint64_t{1} << 0;
inline constexpr std::uint64_t kFeatureViewTextureColor = std::uint64_t{1} << 1;
inline constexpr std::uint64_t kFeatureViewBlockFirst = std::uint64_t{1} << 2;
inline constexpr std::uint64_t kFeatureCompactLightBlocks = std::uint64_t{1} << 3;
inline constexpr std::uint64_t kKnownRequiredFeatures = kFeatureViewOmittedFields | kFeatureViewTextureColor |
                                                        kFeatureViewBlockFirst | kFeatureCompactLightBlocks;
inline constexpr std::uint64_t kKnownOptionalFeatures = 0;

inline constexpr std::size_t kArchiveHeaderBytes = 64;
inline constexpr std::size_t kChunkHeaderBytes = 64;
inline constexpr std::size_t kChunkEntryBytes = 72;
inline constexpr std::uint64_t kChunkAlignment = 4096;  // payloads and the index
inline constexpr char kArchiveMagic[8] = {'O', 'O', 'C', 'A', 'R', 'C', 'H', '\0'};
inline constexpr char kChunkMagic[4] = {'C', 'H', 'N', 'K'};

// The file header at offset 0 (docs/format.md "Archive header").
struct ArchiveHeader {
  std::uint16_t version_major = kArchiveVersionMajor;
  std::uint16_t version_minor = kArchiveVersionMinor;
  std::uint32_t index_entry_count = 0;
  std::uint64_t required_features = 0;
  std::uint64_t optional_features = 0;
  std::uint64_t file_bytes = 0;    // total size of the archive file
  std::uint64_t index_offset = 0;  // byte offset of the index
  std::uint64_t index_checksum = 0;
  std::uint64_t header_checksum = 0;  // XXH3-64 of bytes 0..55 (filled by Encode)
};
// The 64 header bytes, with the header checksum computed over bytes 0..55.
std::vector<std::byte> EncodeArchiveHeader(const ArchiveHeader& header);
// Parses and validates the first 64 bytes of a file of `file_bytes` bytes: magic, version,
// header checksum, required flags, file size (from minor version kArchiveAppendMinor on, a file
// longer than the header's file_bytes is accepted: the bytes after it are an append that has
// not committed), index bounds. `name` prefixes messages. Throws Error(kBadInput) or
// Error(kUnsupported). Safe on untrusted input.
ArchiveHeader DecodeArchiveHeader(std::span<const std::byte> bytes, std::uint64_t file_bytes,
                                  const std::string& name);

// One index entry (docs/format.md "Index entry"). The chunk header on disk repeats kind, id,
// payload bytes, item count, checksum and bounds; the reader checks that both agree.
struct ChunkEntry {
  ChunkKind kind = ChunkKind::kManifest;
  std::uint32_t flags = 0;  // none defined in 1.0; must be 0
  std::uint64_t id = 0;     // unique per kind
  Descriptor descriptor;    // address = byte offset of the chunk header; state bits 0
  std::uint64_t payload_bytes = 0;
  std::uint64_t item_count = 0;  // triangles, VPLs, materials, ... (kind-specific)
  std::uint64_t checksum = 0;    // XXH3-64 of the payload
  Bounds3 bounds;                // of the chunk's content; empty box when meaningless
  std::uint64_t header_offset() const { return descriptor.address(); }
  std::uint64_t payload_offset() const { return descriptor.address() + kChunkHeaderBytes; }
};

// XXH3-64 (seed 0) of `bytes`: the checksum of payloads, the index and the headers.
std::uint64_t Checksum64(std::span<const std::byte> bytes);

// Streams an archive to disk: Create, AddChunk as each chunk is made, Finish.
//
// Writes to `path + ".tmp-<pid>"`; Finish writes the index and header, fsyncs and renames to
// `path`, so an interrupted prep never leaves a file at `path` that looks complete. The
// destructor of an unfinished writer removes the temporary file. Holds at most one chunk's
// header in memory (the payload is written from the caller's span) plus the index entries.
// Errors throw Error(kWriteFailure) naming the path and the errno text. Not thread-safe.
//
// OpenForAppend adds chunks to a finished archive in place instead (docs/format.md "Appending
// to an archive"): they go after its current end, Finish writes a new index after them, fsyncs,
// and only then rewrites the 64-byte header to point at it (one aligned write, fsynced). Until
// that write the file's header still describes the old archive, which readers keep reading
// (they ignore the bytes after its file_bytes); a crash or error before it leaves the old
// archive as it was.
class ArchiveWriter {
 public:
  // Creates (truncates) the temporary file. Throws kWriteFailure.
  static ArchiveWriter Create(const std::filesystem::path& path);
  // Opens the finished archive at `path` for appending, its current chunks kept in the index
  // (RemoveChunk drops one). Takes the archive's append lock (an OFD lock on header padding
  // bytes [64, 128), released when the writer closes or the process dies), so a second
  // appender fails at once: kWriteFailure "... another process is adding to this archive".
  // Drops the bytes an interrupted append left after the archive's end. Throws kBadInput /
  // kUnsupported as ArchiveReader::Open for an archive it cannot read, kWriteFailure when it
  // cannot be opened for writing.
  static ArchiveWriter OpenForAppend(const std::filesystem::path& path);
  ArchiveWriter(ArchiveWriter&& other) noexcept;
  ArchiveWriter& operator=(ArchiveWriter&& other) noexcept;
  ArchiveWriter(const ArchiveWriter&) = delete;
  ArchiveWriter& operator=(const ArchiveWriter&) = delete;
  ~ArchiveWriter();

  // Writes one chunk now (header + payload at the next 4 KiB boundary) and returns its index
  // entry. Preconditions (OOC_CHECK): not finished; (kind, id) not in the index; bounds not
  // NaN. Throws kWriteFailure on an I/O error and kResourceLimit when the archive would
  // outgrow the descriptor's 56-bit address.
  const ChunkEntry& AddChunk(ChunkKind kind, std::uint64_t id, std::span<const std::byte> payload,
                             std::uint64_t item_count, const Bounds3& bounds = Bounds3{});
  // Leaves chunk (kind, id) out of the index Finish writes (appending: the manifest a new one
  // replaces, a replaced view's chunks); its bytes stay in the file, unreferenced. Returns
  // false when the index has no such chunk. Precondition: not finished.
  bool RemoveChunk(ChunkKind kind, std::uint64_t id);
  // Sets required feature bits in the header Finish writes (for the chunks that use them).
  // Precondition (OOC_CHECK): not finished; every bit is in kKnownRequiredFeatures.
  void RequireFeatures(std::uint64_t bits);
  // Writes the index and the header, fsyncs, renames to the final path and fsyncs the
  // directory (appending: writes the index, fsyncs, calls before_header when set, rewrites the
  // header under the header lock and fsyncs; the path must still name the file opened).
  // Precondition: not finished. Throws kWriteFailure (the temporary file is then removed by the
  // destructor; an append that did not reach the header write is cut back to the old end).
  void Finish();

  const std::filesystem::path& path() const { return path_; }
  // Where the chunks are being written: the temporary file, or `path` when appending.
  const std::filesystem::path& temp_path() const { return temp_path_; }
  bool appending() const { return appending_; }
  // Appending: whether Finish reached the header write that commits the append (after which a
  // failure, an fsync's, no longer means the old archive stands).
  bool committed() const { return header_written_; }
  // The descriptor the writer writes through (appending: readable too), -1 once finished.
  int fd() const { return fd_; }
  std::span<const ChunkEntry> entries() const { return entries_; }
  // Bytes written so far (the offset where the next chunk's padding starts).
  std::uint64_t bytes_written() const { return end_; }
  // Called by Finish when appending, after the new index is written and fsynced and before the
  // header points at it: for tests that stop the process there, as a crash would.
  void SetBeforeHeaderHookForTest(std::function<void()> hook) { before_header_ = std::move(hook); }

 private:
  ArchiveWriter() = default;
  void WriteAt(std::uint64_t offset, std::span<const std::byte> bytes, const char* what);
  void FinishAppend(const ArchiveHeader& header, std::span<const std::byte> index);
  void Discard() noexcept;

  std::filesystem::path path_, temp_path_;
  int fd_ = -1;
  bool finished_ = false;
  bool appending_ = false;
  bool header_written_ = false;    // appending: the new header reached the file
  std::uint64_t append_base_ = 0;  // appending: the archive's file_bytes when opened
  std::uint64_t optional_features_ = 0;
  std::uint64_t dev_ = 0, ino_ = 0;  // appending: the file opened, to check the path still names it
  std::uint64_t end_ = kArchiveHeaderBytes;
  std::uint64_t required_features_ = 0;
  std::vector<ChunkEntry> entries_;
  std::set<std::pair<std::uint32_t, std::uint64_t>> keys_;
  std::function<void()> before_header_;
};

// Reads an archive: validates header, index and every chunk header up front, then reads
// and checksum-verifies chunks by index position or by (kind, id).
//
// Safe on untrusted input: every offset and size is checked by subtraction against the file
// size before use; any inconsistency throws Error(kBadInput) naming the file, and the chunk
// id and byte offset where one is involved; a newer major version or an unknown required
// feature flag throws Error(kUnsupported). All const members are safe to call from several
// threads at once (reads are pread / memcpy).
class ArchiveReader {
 public:
  // Opens a file. Throws kBadInput when it cannot be opened or read.
  static ArchiveReader Open(const std::filesystem::path& path);
  // Reads an archive through an already-open descriptor (it is duplicated; the caller keeps its
  // own). `name` prefixes messages. Throws kBadInput when fd is not a readable regular file.
  static ArchiveReader FromFd(int fd, std::string name);
  // Reads an archive held in memory; `bytes` must outlive the reader (it is not copied).
  // `name` prefixes messages.
  static ArchiveReader FromMemory(std::span<const std::byte> bytes, std::string name = "<memory>");

  ArchiveReader(ArchiveReader&&) noexcept;
  ArchiveReader& operator=(ArchiveReader&&) noexcept;
  ~ArchiveReader();

  const std::string& name() const { return name_; }
  // The descriptor a file-backed reader reads through (owned by the reader), -1 for memory.
  int fd() const;
  const ArchiveHeader& header() const { return header_; }
  std::uint64_t file_bytes() const { return header_.file_bytes; }
  std::size_t chunk_count() const { return entries_.size(); }
  std::span<const ChunkEntry> entries() const { return entries_; }
  // Precondition: i < chunk_count() (OOC_CHECK).
  const ChunkEntry& entry(std::size_t i) const;
  // Index position of the chunk (kind, id), or nullopt.
  std::optional<std::size_t> Find(ChunkKind kind, std::uint64_t id) const;
  // Index positions of every chunk of `kind`, in file order.
  std::vector<std::size_t> FindAll(ChunkKind kind) const;

  // Reads chunk i's payload and verifies its checksum. Throws kBadInput "<name>: chunk <id>
  // (<kind>) at byte offset <off>: checksum mismatch" (off = the chunk header's offset).
  std::vector<std::byte> ReadChunk(std::size_t i) const;
  // The same for (kind, id); throws kBadInput when the archive has no such chunk.
  std::vector<std::byte> ReadChunk(ChunkKind kind, std::uint64_t id) const;
  // Reads chunk i's payload into `out` (out.size() == payload_bytes, OOC_CHECK) and verifies it.
  void ReadChunkInto(std::size_t i, std::span<std::byte> out) const;

  // For the shading I/O thread, which reads payloads itself (pread, O_DIRECT, io_uring) into
  // its own buffers: where chunk i's payload lies in the file (4 KiB-aligned offset) and how
  // long it is, and a check of bytes read that way. VerifyPayload throws the same
  // checksum-mismatch Error as ReadChunk (or a size mismatch).
  std::uint64_t PayloadOffset(std::size_t i) const { return entry(i).payload_offset(); }
  std::uint64_t PayloadBytes(std::size_t i) const { return entry(i).payload_bytes; }
  void VerifyPayload(std::size_t i, std::span<const std::byte> payload) const;

  // "<name>: chunk <id> (<kind>) at byte offset <off>", for messages about chunk i (decoders
  // take it as their `where`).
  std::string Where(std::size_t i) const;

  class Source;  // file or memory

 private:
  ArchiveReader() = default;
  static ArchiveReader FromOwnedFd(int fd, std::string name);  // closes fd on failure
  void Load();

  std::string name_;
  std::unique_ptr<Source> source_;
  ArchiveHeader header_;
  std::vector<ChunkEntry> entries_;
  std::vector<std::pair<std::pair<std::uint32_t, std::uint64_t>, std::size_t>> by_key_;  // sorted
};

}  // namespace ooc
