// The archive container: header, 4 KiB-aligned chunks with their headers, index at the end.
// Byte layout in docs/format.md; the reader treats the file as hostile (bounds by
// subtraction, every entry checked against its chunk header before any payload is read).
#include "ooc/format/archive.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#include <xxhash.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "bytes.h"
#include "ooc/format/error.h"
#include "ooc/format/open_beneath.h"

namespace ooc {

using detail::AlignUp;
using detail::Load;
using detail::RangeFits;
using detail::Store;

namespace detail {

std::uint64_t Checksum64(std::span<const std::byte> bytes) { return XXH3_64bits(bytes.data(), bytes.size()); }

std::string Hex64(std::uint64_t v) {
  char buf[24];
  std::snprintf(buf, sizeof buf, "0x%llx", static_cast<unsigned long long>(v));
  return buf;
}

std::string ErrnoText(int err) { return std::strerror(err); }

}  // namespace detail

std::uint64_t Checksum64(std::span<const std::byte> bytes) { return detail::Checksum64(bytes); }

std::string ChunkKindName(ChunkKind kind) {
  switch (kind) {
    case ChunkKind::kManifest:
      return "manifest";
    case ChunkKind::kMaterials:
      return "materials";
    case ChunkKind::kGeometry:
      return "geometry";
    case ChunkKind::kLights:
      return "lights";
    case ChunkKind::kTopLevelBvh:
      return "top_level_bvh";
    case ChunkKind::kTopLevelLightTree:
      return "top_level_light_tree";
    case ChunkKind::kView:
      return "view";
    case ChunkKind::kMeshBlock:
      return "mesh_block";
    case ChunkKind::kLightBlock:
      return "light_block";
    case ChunkKind::kTexture:
      return "texture";
    case ChunkKind::kMaterialTextures:
      return "material_textures";
    case ChunkKind::kShading:
      return "shading";
  }
  return "kind_" + std::to_string(static_cast<std::uint32_t>(kind));
}

bool IsKnownChunkKind(ChunkKind kind) {
  const auto v = static_cast<std::uint32_t>(kind);
  return v >= 1 && v <= 12;
}

namespace {

constexpr std::size_t kHeaderChecksummedBytes = 56;  // the header checksum covers bytes 0..55

bool AnyNaN(const Bounds3& b) {
  for (int k = 0; k < 3; ++k)
    if (std::isnan(b.lo[k]) || std::isnan(b.hi[k])) return true;
  return false;
}

void StoreBounds(std::span<std::byte> out, std::size_t offset, const Bounds3& b) {
  for (int k = 0; k < 3; ++k) Store<float>(out, offset + 4 * k, b.lo[k]);
  for (int k = 0; k < 3; ++k) Store<float>(out, offset + 12 + 4 * k, b.hi[k]);
}
Bounds3 LoadBounds(std::span<const std::byte> in, std::size_t offset) {
  Bounds3 b;
  for (int k = 0; k < 3; ++k) b.lo[k] = Load<float>(in, offset + 4 * k);
  for (int k = 0; k < 3; ++k) b.hi[k] = Load<float>(in, offset + 12 + 4 * k);
  return b;
}
bool SameBits(const Bounds3& a, const Bounds3& b) { return std::memcmp(&a, &b, sizeof(Bounds3)) == 0; }

// Chunk header (64 B): magic, kind, id, payload bytes, item count, checksum, bounds.
std::vector<std::byte> EncodeChunkHeader(const ChunkEntry& e) {
  std::vector<std::byte> out(kChunkHeaderBytes);
  std::memcpy(out.data(), kChunkMagic, 4);
  Store<std::uint32_t>(out, 4, static_cast<std::uint32_t>(e.kind));
  Store<std::uint64_t>(out, 8, e.id);
  Store<std::uint64_t>(out, 16, e.payload_bytes);
  Store<std::uint64_t>(out, 24, e.item_count);
  Store<std::uint64_t>(out, 32, e.checksum);
  StoreBounds(out, 40, e.bounds);
  return out;
}

// Index entry (72 B): kind, flags, id, descriptor, payload bytes, item count, checksum, bounds.
void EncodeEntry(std::span<std::byte> out, const ChunkEntry& e) {
  Store<std::uint32_t>(out, 0, static_cast<std::uint32_t>(e.kind));
  Store<std::uint32_t>(out, 4, e.flags);
  Store<std::uint64_t>(out, 8, e.id);
  Store<std::uint64_t>(out, 16, e.descriptor.bits());
  Store<std::uint64_t>(out, 24, e.payload_bytes);
  Store<std::uint64_t>(out, 32, e.item_count);
  Store<std::uint64_t>(out, 40, e.checksum);
  StoreBounds(out, 48, e.bounds);
}
ChunkEntry DecodeEntry(std::span<const std::byte> in) {
  ChunkEntry e;
  e.kind = static_cast<ChunkKind>(Load<std::uint32_t>(in, 0));
  e.flags = Load<std::uint32_t>(in, 4);
  e.id = Load<std::uint64_t>(in, 8);
  e.descriptor = Descriptor(Load<std::uint64_t>(in, 16));
  e.payload_bytes = Load<std::uint64_t>(in, 24);
  e.item_count = Load<std::uint64_t>(in, 32);
  e.checksum = Load<std::uint64_t>(in, 40);
  e.bounds = LoadBounds(in, 48);
  return e;
}

std::string ChunkWhere(const std::string& name, const ChunkEntry& e) {
  return name + ": chunk " + std::to_string(e.id) + " (" + ChunkKindName(e.kind) + ") at byte offset " +
         std::to_string(e.header_offset());
}

// Open file description locks (fcntl F_OFD_*: per open file, released when its last descriptor
// closes or the process dies, so a crash never leaves a stale lock) on two byte ranges of the
// header page: the header itself, which an appender holds exclusively for the one write that
// commits (readers take it shared for the moment they read the header, so none sees a torn
// one), and the padding after it, which an appender holds for its whole run.
constexpr off_t kHeaderLockStart = 0, kHeaderLockBytes = off_t(kArchiveHeaderBytes);
constexpr off_t kAppendLockStart = off_t(kArchiveHeaderBytes), kAppendLockBytes = 64;

// Returns 0, or the errno of a failed lock.
int OfdLock(int fd, short type, off_t start, off_t length, bool wait) {
  struct flock fl {};
  fl.l_type = type;
  fl.l_whence = SEEK_SET;
  fl.l_start = start;
  fl.l_len = length;
  for (;;) {
    if (::fcntl(fd, wait ? F_OFD_SETLKW : F_OFD_SETLK, &fl) == 0) return 0;
    if (errno != EINTR) return errno;
  }
}

// True for the errors a file system gives when it has no such locks (then the lock is skipped).
bool LocksUnsupported(int err) {
  return err == EINVAL || err == ENOLCK || err == ENOSYS || err == EOPNOTSUPP;
}

// Holds the header lock (shared or exclusive) for one scope; a file system without OFD locks
// is read and written without it.
class HeaderLock {
 public:
  HeaderLock(int fd, short type) : fd_(fd) {
    if (fd_ >= 0 && OfdLock(fd_, type, kHeaderLockStart, kHeaderLockBytes, true) != 0) fd_ = -1;
  }
  ~HeaderLock() {
    if (fd_ >= 0) OfdLock(fd_, F_UNLCK, kHeaderLockStart, kHeaderLockBytes, false);
  }
  HeaderLock(const HeaderLock&) = delete;
  HeaderLock& operator=(const HeaderLock&) = delete;

 private:
  int fd_;
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Header.

std::vector<std::byte> EncodeArchiveHeader(const ArchiveHeader& h) {
  std::vector<std::byte> out(kArchiveHeaderBytes);
  std::memcpy(out.data(), kArchiveMagic, 8);
  Store<std::uint16_t>(out, 8, h.version_major);
  Store<std::uint16_t>(out, 10, h.version_minor);
  Store<std::uint32_t>(out, 12, h.index_entry_count);
  Store<std::uint64_t>(out, 16, h.required_features);
  Store<std::uint64_t>(out, 24, h.optional_features);
  Store<std::uint64_t>(out, 32, h.file_bytes);
  Store<std::uint64_t>(out, 40, h.index_offset);
  Store<std::uint64_t>(out, 48, h.index_checksum);
  Store<std::uint64_t>(out, 56,
                       detail::Checksum64(std::span<const std::byte>(out).first(kHeaderChecksummedBytes)));
  return out;
}

ArchiveHeader DecodeArchiveHeader(std::span<const std::byte> bytes, std::uint64_t file_bytes,
                                  const std::string& name) {
  if (bytes.size() < kArchiveHeaderBytes || file_bytes < kArchiveHeaderBytes)
    ThrowBadInput(name + ": file is " + std::to_string(std::min<std::uint64_t>(bytes.size(), file_bytes)) +
                  " bytes, smaller than the 64-byte archive header (truncated, or not an archive)");
  if (std::memcmp(bytes.data(), kArchiveMagic, 8) != 0)
    ThrowBadInput(name + ": not an ooc archive (bad magic at byte offset 0; expected \"OOCARCH\\0\")");
  ArchiveHeader h;
  h.version_major = Load<std::uint16_t>(bytes, 8);
  h.version_minor = Load<std::uint16_t>(bytes, 10);
  // The version comes before the checksum: a newer major version may lay out its header
  // differently, and its reader deserves "newer version", not "checksum mismatch".
  if (h.version_major > kArchiveVersionMajor)
    ThrowUnsupported(name + ": archive format version " + std::to_string(h.version_major) + "." +
                     std::to_string(h.version_minor) + " is newer than this build (max " +
                     std::to_string(kArchiveVersionMajor) + "." + std::to_string(kArchiveVersionMinor) + ")");
  if (h.version_major < 1)
    ThrowUnsupported(name + ": archive format version " + std::to_string(h.version_major) + "." +
                     std::to_string(h.version_minor) +
                     " predates this build's oldest supported version (1.0)");
  h.index_entry_count = Load<std::uint32_t>(bytes, 12);
  h.required_features = Load<std::uint64_t>(bytes, 16);
  h.optional_features = Load<std::uint64_t>(bytes, 24);
  h.file_bytes = Load<std::uint64_t>(bytes, 32);
  h.index_offset = Load<std::uint64_t>(bytes, 40);
  h.index_checksum = Load<std::uint64_t>(bytes, 48);
  h.header_checksum = Load<std::uint64_t>(bytes, 56);
  if (detail::ChecksumMismatch(detail::Checksum64(bytes.first(kHeaderChecksummedBytes)), h.header_checksum))
    ThrowBadInput(name +
                  ": archive header checksum mismatch (header bytes 0..55, checksum at byte offset 56)");
  if (const std::uint64_t unknown = h.required_features & ~kKnownRequiredFeatures) {
    const int bit = std::countr_zero(unknown);
    ThrowUnsupported(name + ": archive requires feature flag bit " + std::to_string(bit) + " (" +
                     detail::Hex64(std::uint64_t{1} << bit) +
                     ") that this build does not know (required flags " + detail::Hex64(h.required_features) +
                     ")");
  }
  if (file_bytes < h.file_bytes)
    ThrowBadInput(name + ": archive is truncated: the header says " + std::to_string(h.file_bytes) +
                  " bytes, the file has " + std::to_string(file_bytes));
  // From 1.3 on, bytes after file_bytes are an append that has not (or never) committed: the
  // header still describes the archive before it, which is complete.
  if (file_bytes > h.file_bytes && h.version_minor < kArchiveAppendMinor)
    ThrowBadInput(name + ": archive has " + std::to_string(file_bytes - h.file_bytes) +
                  " unexpected trailing bytes after byte offset " + std::to_string(h.file_bytes));
  // The index fills the end of the file exactly; checked by subtraction.
  if (h.index_offset < kArchiveHeaderBytes || h.index_offset % kChunkAlignment != 0 ||
      h.index_offset > h.file_bytes)
    ThrowBadInput(name + ": index offset " + std::to_string(h.index_offset) +
                  " is not a 4 KiB-aligned offset within the " + std::to_string(h.file_bytes) + "-byte file");
  if ((h.file_bytes - h.index_offset) / kChunkEntryBytes != h.index_entry_count ||
      (h.file_bytes - h.index_offset) % kChunkEntryBytes != 0)
    ThrowBadInput(name + ": index at byte offset " + std::to_string(h.index_offset) + " holds " +
                  std::to_string(h.file_bytes - h.index_offset) + " bytes, not " +
                  std::to_string(h.index_entry_count) + " entries of " + std::to_string(kChunkEntryBytes) +
                  " bytes");
  return h;
}

// ---------------------------------------------------------------------------------------------
// Writer.

ArchiveWriter ArchiveWriter::Create(const std::filesystem::path& path) {
  ArchiveWriter w;
  w.path_ = path;
  w.temp_path_ = path;
  w.temp_path_ += ".tmp-" + std::to_string(::getpid());
  CheckRegularOutput(path, "archive");
  w.fd_ = ::open(w.temp_path_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (w.fd_ < 0)
    ThrowWriteFailure(w.temp_path_.string() + ": cannot create archive: " + detail::ErrnoText(errno));
  return w;
}

ArchiveWriter ArchiveWriter::OpenForAppend(const std::filesystem::path& path) {
  ArchiveWriter w;
  w.path_ = path;
  w.temp_path_ = path;
  w.appending_ = true;
  w.finished_ = true;  // nothing to undo until the archive is validated below
  // Non-blocking: a FIFO at the path is refused by the regular-file check, not waited on.
  w.fd_ = ::open(path.c_str(), O_RDWR | O_CLOEXEC | O_NONBLOCK);
  if (w.fd_ < 0) {
    const int err = errno;
    if (err == ENOENT || err == ENOTDIR)
      ThrowBadInput(path.string() + ": cannot open archive: " + detail::ErrnoText(err));
    if (err == EISDIR) ThrowBadInput(path.string() + ": not a regular file (a directory)");
    ThrowWriteFailure(path.string() + ": cannot open the archive for writing: " + detail::ErrnoText(err));
  }
  struct stat st {};
  if (::fstat(w.fd_, &st) != 0 || !S_ISREG(st.st_mode)) ThrowBadInput(path.string() + ": not a regular file");
  if (const int err = OfdLock(w.fd_, F_WRLCK, kAppendLockStart, kAppendLockBytes, false)) {
    if (err == EAGAIN || err == EACCES)
      ThrowWriteFailure(path.string() +
                        ": another process is adding to this archive (ooc-prep view); try again when it "
                        "has finished");
    if (!LocksUnsupported(err))
      ThrowWriteFailure(path.string() + ": cannot lock the archive for appending: " + detail::ErrnoText(err));
    // No OFD locks on this file system: appends are not serialised against each other.
  }
  // The header and index as they are now; no other appender can change them while we hold the
  // append lock.
  {
    const ArchiveReader current = ArchiveReader::FromFd(w.fd_, path.string());
    const ArchiveHeader& h = current.header();
    if (h.version_major != kArchiveVersionMajor || h.version_minor > kArchiveVersionMinor)
      ThrowUnsupported(path.string() + ": archive format " + std::to_string(h.version_major) + "." +
                       std::to_string(h.version_minor) + " is newer than this build's " +
                       std::to_string(kArchiveVersionMajor) + "." + std::to_string(kArchiveVersionMinor) +
                       ": add to it with the ooc-prep that wrote it");
    w.entries_.assign(current.entries().begin(), current.entries().end());
    for (const ChunkEntry& e : w.entries_) w.keys_.emplace(static_cast<std::uint32_t>(e.kind), e.id);
    w.required_features_ = h.required_features;
    w.optional_features_ = h.optional_features;
    w.append_base_ = h.file_bytes;
    w.end_ = h.file_bytes;
  }
  // An interrupted append's chunks and index lie after the archive's end: drop them (readers
  // never read past file_bytes, so none of them is using those bytes).
  if (std::uint64_t(st.st_size) > w.append_base_ && ::ftruncate(w.fd_, off_t(w.append_base_)) != 0)
    ThrowWriteFailure(path.string() + ": cannot cut off an interrupted append: " + detail::ErrnoText(errno));
  w.dev_ = std::uint64_t(st.st_dev);
  w.ino_ = std::uint64_t(st.st_ino);
  w.finished_ = false;
  return w;
}

ArchiveWriter::ArchiveWriter(ArchiveWriter&& o) noexcept
    : path_(std::move(o.path_)),
      temp_path_(std::move(o.temp_path_)),
      fd_(std::exchange(o.fd_, -1)),
      finished_(std::exchange(o.finished_, true)),
      appending_(o.appending_),
      header_written_(o.header_written_),
      append_base_(o.append_base_),
      optional_features_(o.optional_features_),
      dev_(o.dev_),
      ino_(o.ino_),
      end_(o.end_),
      required_features_(o.required_features_),
      entries_(std::move(o.entries_)),
      keys_(std::move(o.keys_)),
      before_header_(std::move(o.before_header_)) {}

ArchiveWriter& ArchiveWriter::operator=(ArchiveWriter&& o) noexcept {
  if (this != &o) {
    Discard();
    path_ = std::move(o.path_);
    temp_path_ = std::move(o.temp_path_);
    fd_ = std::exchange(o.fd_, -1);
    finished_ = std::exchange(o.finished_, true);
    appending_ = o.appending_;
    header_written_ = o.header_written_;
    append_base_ = o.append_base_;
    optional_features_ = o.optional_features_;
    dev_ = o.dev_;
    ino_ = o.ino_;
    end_ = o.end_;
    required_features_ = o.required_features_;
    entries_ = std::move(o.entries_);
    keys_ = std::move(o.keys_);
    before_header_ = std::move(o.before_header_);
  }
  return *this;
}

ArchiveWriter::~ArchiveWriter() { Discard(); }

void ArchiveWriter::Discard() noexcept {
  // An append that failed before its header write leaves the old archive: cut the file back to
  // it (best effort; readers ignore what is left after file_bytes anyway).
  if (fd_ >= 0 && appending_ && !finished_ && !header_written_) (void)::ftruncate(fd_, off_t(append_base_));
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  if (!finished_ && !appending_ && !temp_path_.empty()) ::unlink(temp_path_.c_str());
  finished_ = true;
}

void ArchiveWriter::WriteAt(std::uint64_t offset, std::span<const std::byte> bytes, const char* what) {
  while (!bytes.empty()) {
    const ssize_t n = ::pwrite(fd_, bytes.data(), bytes.size(), off_t(offset));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      ThrowWriteFailure(temp_path_.string() + ": writing " + what + " at byte offset " +
                        std::to_string(offset) +
                        " failed: " + (n < 0 ? detail::ErrnoText(errno) : std::string("no progress")));
    bytes = bytes.subspan(std::size_t(n));
    offset += std::uint64_t(n);
  }
}

const ChunkEntry& ArchiveWriter::AddChunk(ChunkKind kind, std::uint64_t id,
                                          std::span<const std::byte> payload, std::uint64_t item_count,
                                          const Bounds3& bounds) {
  OOC_CHECK(fd_ >= 0 && !finished_);
  OOC_CHECK(!AnyNaN(bounds));
  OOC_CHECK(keys_.emplace(static_cast<std::uint32_t>(kind), id).second);  // (kind, id) is unique
  const std::uint64_t payload_offset = AlignUp(end_ + kChunkHeaderBytes, kChunkAlignment);
  // The payload's end and the index after it must stay addressable by the 56-bit descriptor.
  if (payload_offset > Descriptor::kMaxAddress || payload.size() > Descriptor::kMaxAddress - payload_offset ||
      Descriptor::kMaxAddress - payload_offset - payload.size() < 2 * kChunkAlignment)
    ThrowResourceLimit(temp_path_.string() + ": archive would exceed the descriptor's 56-bit address space");
  ChunkEntry e;
  e.kind = kind;
  e.id = id;
  e.descriptor = Descriptor::FromAddress(payload_offset - kChunkHeaderBytes);
  e.payload_bytes = payload.size();
  e.item_count = item_count;
  e.checksum = detail::Checksum64(payload);
  e.bounds = bounds;
  WriteAt(e.header_offset(), EncodeChunkHeader(e), "a chunk header");
  WriteAt(payload_offset, payload, "a chunk payload");
  end_ = payload_offset + payload.size();
  entries_.push_back(e);
  return entries_.back();
}

bool ArchiveWriter::RemoveChunk(ChunkKind kind, std::uint64_t id) {
  OOC_CHECK(!finished_);
  const auto it = std::find_if(entries_.begin(), entries_.end(),
                               [&](const ChunkEntry& e) { return e.kind == kind && e.id == id; });
  if (it == entries_.end()) return false;
  entries_.erase(it);
  keys_.erase({static_cast<std::uint32_t>(kind), id});
  return true;
}

void ArchiveWriter::RequireFeatures(std::uint64_t bits) {
  OOC_CHECK(!finished_ && (bits & ~kKnownRequiredFeatures) == 0);
  required_features_ |= bits;
}

void ArchiveWriter::Finish() {
  OOC_CHECK(fd_ >= 0 && !finished_);
  OOC_CHECK(entries_.size() <= UINT32_MAX);
  ArchiveHeader h;
  h.required_features = required_features_;
  h.optional_features = optional_features_;
  h.index_entry_count = std::uint32_t(entries_.size());
  h.index_offset = AlignUp(end_, kChunkAlignment);
  std::vector<std::byte> index(entries_.size() * kChunkEntryBytes);
  for (std::size_t i = 0; i < entries_.size(); ++i)
    EncodeEntry(std::span<std::byte>(index).subspan(i * kChunkEntryBytes, kChunkEntryBytes), entries_[i]);
  h.index_checksum = detail::Checksum64(index);
  h.file_bytes = h.index_offset + index.size();
  if (appending_) return FinishAppend(h, index);
  // The padding before the index may be a hole; an explicit zero write at its end fixes the
  // file size even for an empty index.
  if (index.empty()) {
    if (::ftruncate(fd_, off_t(h.file_bytes)) != 0)
      ThrowWriteFailure(temp_path_.string() +
                        ": setting the archive size failed: " + detail::ErrnoText(errno));
  } else {
    WriteAt(h.index_offset, index, "the index");
  }
  WriteAt(0, EncodeArchiveHeader(h), "the archive header");
  if (::fsync(fd_) != 0)
    ThrowWriteFailure(temp_path_.string() + ": fsync failed: " + detail::ErrnoText(errno));
  const int fd = std::exchange(fd_, -1);
  if (::close(fd) != 0)
    ThrowWriteFailure(temp_path_.string() + ": close failed: " + detail::ErrnoText(errno));
  std::error_code ec;
  std::filesystem::rename(temp_path_, path_, ec);
  if (ec)
    ThrowWriteFailure(path_.string() + ": renaming " + temp_path_.string() + " failed: " + ec.message());
  finished_ = true;
  // Make the rename itself durable; a failure here leaves a complete archive, so only report it.
  std::filesystem::path dir = path_.parent_path();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    const int rc = ::fsync(dfd);
    const int err = errno;
    ::close(dfd);
    if (rc != 0 && err != EINVAL)
      ThrowWriteFailure(dir.string() + ": fsync of the directory failed: " + detail::ErrnoText(err));
  }
}

void ArchiveWriter::FinishAppend(const ArchiveHeader& h, std::span<const std::byte> index) {
  // 1. The new index after the new chunks, durable before anything points at it.
  WriteAt(h.index_offset, index, "the index");
  if (::fsync(fd_) != 0) ThrowWriteFailure(path_.string() + ": fsync failed: " + detail::ErrnoText(errno));
  if (before_header_) before_header_();
  // 2. Nobody replaced the archive under us (an `ooc-prep build -o` of the same path renames a
  // new file over it): committing to the unlinked old file would silently lose the chunks.
  struct stat st {};
  if (::stat(path_.c_str(), &st) != 0 || std::uint64_t(st.st_dev) != dev_ || std::uint64_t(st.st_ino) != ino_)
    ThrowWriteFailure(path_.string() +
                      ": the archive was replaced by another file while this append ran; "
                      "nothing was added");
  // 3. The commit: one 64-byte write at offset 0 (inside one sector), under the header lock so a
  // reader opening now reads either the old header or the new one, never a mix.
  const std::vector<std::byte> header = EncodeArchiveHeader(h);
  {
    const HeaderLock lock(fd_, F_WRLCK);
    WriteAt(0, header, "the archive header");
    header_written_ = true;
  }
  if (::fsync(fd_) != 0)
    ThrowWriteFailure(path_.string() + ": fsync of the new header failed: " + detail::ErrnoText(errno));
  const int fd = std::exchange(fd_, -1);
  finished_ = true;
  if (::close(fd) != 0) ThrowWriteFailure(path_.string() + ": close failed: " + detail::ErrnoText(errno));
}

// ---------------------------------------------------------------------------------------------
// Reader.

class ArchiveReader::Source {
 public:
  virtual ~Source() = default;
  virtual std::uint64_t size() const = 0;
  // Precondition: RangeFits(offset, out.size(), size()). Throws kBadInput on a read error.
  virtual void Read(std::uint64_t offset, std::span<std::byte> out) const = 0;
  virtual int fd() const { return -1; }
  // Re-reads the size of a file that may have grown since it was opened (an append).
  virtual void Refresh() {}
};

namespace {

class MemorySource final : public ArchiveReader::Source {
 public:
  explicit MemorySource(std::span<const std::byte> bytes) : bytes_(bytes) {}
  std::uint64_t size() const override { return bytes_.size(); }
  void Read(std::uint64_t offset, std::span<std::byte> out) const override {
    OOC_CHECK(RangeFits(offset, out.size(), bytes_.size()));
    if (!out.empty()) std::memcpy(out.data(), bytes_.data() + offset, out.size());
  }

 private:
  std::span<const std::byte> bytes_;
};

class FileSource final : public ArchiveReader::Source {
 public:
  FileSource(int fd, std::uint64_t size, std::string name) : fd_(fd), size_(size), name_(std::move(name)) {}
  ~FileSource() override { ::close(fd_); }
  int fd() const override { return fd_; }
  std::uint64_t size() const override { return size_; }
  void Refresh() override {
    struct stat st {};
    if (::fstat(fd_, &st) == 0) size_ = std::uint64_t(st.st_size);
  }
  void Read(std::uint64_t offset, std::span<std::byte> out) const override {
    OOC_CHECK(RangeFits(offset, out.size(), size_));
    while (!out.empty()) {
      const ssize_t n = ::pread(fd_, out.data(), out.size(), off_t(offset));
      if (n < 0 && errno == EINTR) continue;
      if (n < 0)
        ThrowBadInput(name_ + ": read at byte offset " + std::to_string(offset) +
                      " failed: " + detail::ErrnoText(errno));
      if (n == 0)
        ThrowBadInput(name_ + ": unexpected end of file at byte offset " + std::to_string(offset) +
                      " (file shrank?)");
      out = out.subspan(std::size_t(n));
      offset += std::uint64_t(n);
    }
  }

 private:
  int fd_;
  std::uint64_t size_;
  std::string name_;
};

}  // namespace

ArchiveReader::ArchiveReader(ArchiveReader&&) noexcept = default;
ArchiveReader& ArchiveReader::operator=(ArchiveReader&&) noexcept = default;
ArchiveReader::~ArchiveReader() = default;

ArchiveReader ArchiveReader::Open(const std::filesystem::path& path) {
  BeneathFile f = OpenRegular(path);  // non-blocking: a FIFO is refused, not waited on
  if (!f.fd) ThrowBadInput(path.string() + ": cannot open archive: " + f.detail);
  return FromOwnedFd(f.fd.release(), path.string());
}

ArchiveReader ArchiveReader::FromFd(int fd, std::string name) {
  const int own = ::fcntl(fd, F_DUPFD_CLOEXEC, 0);
  if (own < 0) ThrowBadInput(name + ": cannot use the archive's descriptor: " + detail::ErrnoText(errno));
  return FromOwnedFd(own, std::move(name));
}

ArchiveReader ArchiveReader::FromOwnedFd(int fd, std::string name) {
  ArchiveReader r;
  r.name_ = std::move(name);
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    const int err = errno;
    ::close(fd);
    ThrowBadInput(r.name_ + ": not a regular file" + (err ? ": " + detail::ErrnoText(err) : std::string()));
  }
  r.source_ = std::make_unique<FileSource>(fd, std::uint64_t(st.st_size), r.name_);
  r.Load();
  return r;
}

int ArchiveReader::fd() const { return source_->fd(); }

ArchiveReader ArchiveReader::FromMemory(std::span<const std::byte> bytes, std::string name) {
  ArchiveReader r;
  r.name_ = std::move(name);
  r.source_ = std::make_unique<MemorySource>(bytes);
  r.Load();
  return r;
}

void ArchiveReader::Load() {
  std::uint64_t size = 0;
  std::vector<std::byte> head;
  {
    // An appender rewrites the header in place under this lock (ArchiveWriter::OpenForAppend),
    // after the chunks and index it names are in the file, and never writes them again; so the
    // size read under the lock covers the header read under it.
    const HeaderLock lock(source_->fd(), F_RDLCK);
    source_->Refresh();
    size = source_->size();
    head.resize(std::size_t(std::min<std::uint64_t>(size, kArchiveHeaderBytes)));
    source_->Read(0, head);
  }
  header_ = DecodeArchiveHeader(head, size, name_);

  // DecodeArchiveHeader proved index_offset + count * 72 == file_bytes <= the file's size.
  std::vector<std::byte> index(std::size_t(header_.index_entry_count) * kChunkEntryBytes);
  source_->Read(header_.index_offset, index);
  if (detail::ChecksumMismatch(detail::Checksum64(index), header_.index_checksum))
    ThrowBadInput(name_ + ": index checksum mismatch (index at byte offset " +
                  std::to_string(header_.index_offset) + ")");

  entries_.reserve(header_.index_entry_count);
  std::uint64_t prev_end = kArchiveHeaderBytes;  // chunks lie in file order, without overlap
  std::vector<std::byte> chunk_header(kChunkHeaderBytes);
  for (std::size_t i = 0; i < header_.index_entry_count; ++i) {
    const std::uint64_t entry_offset = header_.index_offset + i * kChunkEntryBytes;
    const ChunkEntry e =
        DecodeEntry(std::span<const std::byte>(index).subspan(i * kChunkEntryBytes, kChunkEntryBytes));
    const std::string at = name_ + ": index entry " + std::to_string(i) + " (byte offset " +
                           std::to_string(entry_offset) + ", chunk " + std::to_string(e.id) + ", " +
                           ChunkKindName(e.kind) + ")";
    if (e.descriptor.bits() & Descriptor::kStateMask)
      ThrowBadInput(at + ": descriptor " + detail::Hex64(e.descriptor.bits()) +
                    " has lock/residency/reserved bits set (they must be 0 on disk)");
    if (e.flags != 0) ThrowBadInput(at + ": unknown chunk flags " + detail::Hex64(e.flags));
    const std::uint64_t header_offset = e.header_offset();
    if (header_offset < prev_end || header_offset > header_.index_offset)
      ThrowBadInput(at + ": chunk header offset " + std::to_string(header_offset) +
                    " overlaps the previous chunk or lies outside the chunk area [" +
                    std::to_string(prev_end) + ", " + std::to_string(header_.index_offset) + ")");
    if (e.payload_offset() % kChunkAlignment != 0)
      ThrowBadInput(at + ": payload offset " + std::to_string(e.payload_offset()) + " is not 4 KiB-aligned");
    if (!RangeFits(e.payload_offset(), e.payload_bytes, header_.index_offset))
      ThrowBadInput(at + ": payload of " + std::to_string(e.payload_bytes) + " bytes at byte offset " +
                    std::to_string(e.payload_offset()) + " runs past the index at byte offset " +
                    std::to_string(header_.index_offset));
    if (AnyNaN(e.bounds)) ThrowBadInput(at + ": bounds are NaN");
    source_->Read(header_offset, chunk_header);
    const std::vector<std::byte> want = EncodeChunkHeader(e);
    if (std::memcmp(chunk_header.data(), kChunkMagic, 4) != 0)
      ThrowBadInput(ChunkWhere(name_, e) + ": bad chunk header magic (expected \"CHNK\")");
    if (std::memcmp(chunk_header.data(), want.data(), kChunkHeaderBytes) != 0) {
      const std::span<const std::byte> ch(chunk_header);
      std::string field = "bounds";
      if (detail::Load<std::uint32_t>(ch, 4) != static_cast<std::uint32_t>(e.kind))
        field = "kind";
      else if (detail::Load<std::uint64_t>(ch, 8) != e.id)
        field = "id";
      else if (detail::Load<std::uint64_t>(ch, 16) != e.payload_bytes)
        field = "payload bytes";
      else if (detail::Load<std::uint64_t>(ch, 24) != e.item_count)
        field = "item count";
      else if (detail::Load<std::uint64_t>(ch, 32) != e.checksum)
        field = "checksum";
      else if (!SameBits(LoadBounds(ch, 40), e.bounds))
        field = "bounds";
      ThrowBadInput(ChunkWhere(name_, e) + ": chunk header disagrees with index entry " + std::to_string(i) +
                    " (" + field + ")");
    }
    prev_end = e.payload_offset() + e.payload_bytes;
    entries_.push_back(e);
  }

  by_key_.reserve(entries_.size());
  for (std::size_t i = 0; i < entries_.size(); ++i)
    by_key_.push_back({{static_cast<std::uint32_t>(entries_[i].kind), entries_[i].id}, i});
  std::sort(by_key_.begin(), by_key_.end());
  for (std::size_t k = 1; k < by_key_.size(); ++k)
    if (by_key_[k].first == by_key_[k - 1].first)
      ThrowBadInput(ChunkWhere(name_, entries_[by_key_[k].second]) +
                    ": duplicate chunk (same kind and id as the chunk at byte offset " +
                    std::to_string(entries_[by_key_[k - 1].second].header_offset()) + ")");
}

const ChunkEntry& ArchiveReader::entry(std::size_t i) const {
  OOC_CHECK(i < entries_.size());
  return entries_[i];
}

std::optional<std::size_t> ArchiveReader::Find(ChunkKind kind, std::uint64_t id) const {
  const std::pair<std::uint32_t, std::uint64_t> key{static_cast<std::uint32_t>(kind), id};
  auto it = std::lower_bound(by_key_.begin(), by_key_.end(), key,
                             [](const auto& a, const auto& k) { return a.first < k; });
  if (it == by_key_.end() || it->first != key) return std::nullopt;
  return it->second;
}

std::vector<std::size_t> ArchiveReader::FindAll(ChunkKind kind) const {
  std::vector<std::size_t> out;
  for (std::size_t i = 0; i < entries_.size(); ++i)
    if (entries_[i].kind == kind) out.push_back(i);
  return out;
}

std::string ArchiveReader::Where(std::size_t i) const { return ChunkWhere(name_, entry(i)); }

void ArchiveReader::VerifyPayload(std::size_t i, std::span<const std::byte> payload) const {
  const ChunkEntry& e = entry(i);
  if (payload.size() != e.payload_bytes)
    ThrowBadInput(Where(i) + ": payload is " + std::to_string(payload.size()) + " bytes, the index says " +
                  std::to_string(e.payload_bytes));
  if (detail::ChecksumMismatch(detail::Checksum64(payload), e.checksum))
    ThrowBadInput(Where(i) + ": checksum mismatch");
}

void ArchiveReader::ReadChunkInto(std::size_t i, std::span<std::byte> out) const {
  const ChunkEntry& e = entry(i);
  OOC_CHECK(out.size() == e.payload_bytes);
  source_->Read(e.payload_offset(), out);  // Load() proved the range lies within the file
  VerifyPayload(i, out);
}

std::vector<std::byte> ArchiveReader::ReadChunk(std::size_t i) const {
  std::vector<std::byte> out(std::size_t(entry(i).payload_bytes));
  ReadChunkInto(i, out);
  return out;
}

std::vector<std::byte> ArchiveReader::ReadChunk(ChunkKind kind, std::uint64_t id) const {
  const auto i = Find(kind, id);
  if (!i)
    ThrowBadInput(name_ + ": archive has no " + ChunkKindName(kind) + " chunk with id " + std::to_string(id));
  return ReadChunk(*i);
}

}  // namespace ooc
