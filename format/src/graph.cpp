// The submatrix-geometry graph of the paper's "Data Layout of the Graph" and its "OOCGRAPH" file
// (docs/format.md).
#include "ooc/format/graph.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>

#include "bytes.h"
#include "ooc/format/error.h"
#include "ooc/format/open_beneath.h"

namespace ooc {

using detail::AlignUp;
using detail::Load;
using detail::Store;

std::uint32_t MakeNodeId(std::uint32_t submatrix, std::uint32_t mesh_block) {
  if (mesh_block >= kMaxMeshBlocks)
    ThrowResourceLimit("more than " + std::to_string(kMaxMeshBlocks) +
                       " mesh blocks: raise --block-bytes (graph node ids hold 13 bits of mesh block)");
  if (submatrix >= kMaxSubmatrices)
    ThrowResourceLimit("more than " + std::to_string(kMaxSubmatrices) +
                       " submatrices: raise --device-budget (graph node ids hold 19 bits of submatrix)");
  return (submatrix << kNodeIdMeshBlockBits) | mesh_block;
}

std::span<const std::uint32_t> Graph::SubmatrixVertices(std::uint32_t i) const {
  OOC_CHECK(i < submatrix_count && submatrix_index.size() == std::size_t(submatrix_count) + 1);
  return std::span<const std::uint32_t>(submatrix_data)
      .subspan(std::size_t(submatrix_index[i]), std::size_t(submatrix_index[i + 1] - submatrix_index[i]));
}

std::span<const std::uint32_t> Graph::MeshBlockVertices(std::uint32_t j) const {
  OOC_CHECK(j < mesh_block_count && mesh_index.size() == std::size_t(mesh_block_count) + 1);
  return std::span<const std::uint32_t>(mesh_data).subspan(std::size_t(mesh_index[j]),
                                                           std::size_t(mesh_index[j + 1] - mesh_index[j]));
}

Graph BuildGraph(std::uint32_t submatrix_count, std::uint32_t mesh_block_count,
                 std::span<const GraphVertex> vertices) {
  // The largest ids must fit, whether or not a vertex uses them.
  if (mesh_block_count > 0) MakeNodeId(0, mesh_block_count - 1);
  if (submatrix_count > 0) MakeNodeId(submatrix_count - 1, 0);
  Graph g;
  g.submatrix_count = submatrix_count;
  g.mesh_block_count = mesh_block_count;
  g.submatrix_data.reserve(vertices.size());
  for (const GraphVertex& v : vertices) {
    OOC_CHECK(v.submatrix < submatrix_count && v.mesh_block < mesh_block_count);
    g.submatrix_data.push_back(MakeNodeId(v.submatrix, v.mesh_block));
  }
  // Sorted node ids are sorted by (submatrix, mesh block): the submatrix ordering.
  std::sort(g.submatrix_data.begin(), g.submatrix_data.end());
  g.submatrix_data.erase(std::unique(g.submatrix_data.begin(), g.submatrix_data.end()),
                         g.submatrix_data.end());
  g.submatrix_index.assign(std::size_t(submatrix_count) + 1, 0);
  g.mesh_index.assign(std::size_t(mesh_block_count) + 1, 0);
  for (std::uint32_t id : g.submatrix_data) {
    ++g.submatrix_index[NodeIdSubmatrix(id) + 1];
    ++g.mesh_index[NodeIdMeshBlock(id) + 1];
  }
  for (std::size_t i = 1; i < g.submatrix_index.size(); ++i) g.submatrix_index[i] += g.submatrix_index[i - 1];
  for (std::size_t j = 1; j < g.mesh_index.size(); ++j) g.mesh_index[j] += g.mesh_index[j - 1];
  // A stable counting sort by mesh block keeps each block's vertices in submatrix order.
  g.mesh_data.resize(g.submatrix_data.size());
  std::vector<std::uint64_t> cursor(g.mesh_index.begin(), g.mesh_index.end() - 1);
  for (std::uint32_t id : g.submatrix_data) g.mesh_data[std::size_t(cursor[NodeIdMeshBlock(id)]++)] = id;
  return g;
}

namespace {

void CheckIndex(const std::vector<std::uint64_t>& index, std::size_t count, std::uint64_t vertices,
                const char* what, const std::string& name) {
  if (index.size() != count + 1) ThrowBadInput(name + ": " + what + " index has the wrong number of entries");
  if (index[0] != 0) ThrowBadInput(name + ": " + what + " index does not start at 0");
  for (std::size_t i = 1; i < index.size(); ++i)
    if (index[i] < index[i - 1])
      ThrowBadInput(name + ": " + what + " index entry " + std::to_string(i) + " (" +
                    std::to_string(index[i]) + ") is smaller than the one before it (" +
                    std::to_string(index[i - 1]) + ")");
  if (index[count] != vertices)
    ThrowBadInput(name + ": " + what + " index ends at " + std::to_string(index[count]) +
                  ", not at the vertex count " + std::to_string(vertices));
}

}  // namespace

void ValidateGraph(const Graph& g, const std::string& name) {
  if (g.mesh_block_count > kMaxMeshBlocks || g.submatrix_count > kMaxSubmatrices)
    ThrowBadInput(name + ": graph has " + std::to_string(g.submatrix_count) + " submatrices and " +
                  std::to_string(g.mesh_block_count) + " mesh blocks, more than node ids hold");
  const std::uint64_t v = g.submatrix_data.size();
  if (g.mesh_data.size() != v)
    ThrowBadInput(name + ": the mesh data array holds " + std::to_string(g.mesh_data.size()) +
                  " vertices, the submatrix data array " + std::to_string(v));
  CheckIndex(g.submatrix_index, g.submatrix_count, v, "submatrix", name);
  CheckIndex(g.mesh_index, g.mesh_block_count, v, "mesh block", name);
  for (std::uint32_t i = 0; i < g.submatrix_count; ++i) {
    for (std::uint64_t k = g.submatrix_index[i]; k < g.submatrix_index[i + 1]; ++k) {
      const std::uint32_t id = g.submatrix_data[std::size_t(k)];
      if (NodeIdSubmatrix(id) != i || NodeIdMeshBlock(id) >= g.mesh_block_count)
        ThrowBadInput(name + ": submatrix data entry " + std::to_string(k) + " (node id " +
                      detail::Hex64(id) + ") is not a vertex of submatrix " + std::to_string(i) +
                      " with a mesh block below " + std::to_string(g.mesh_block_count));
      if (k > g.submatrix_index[i] && id <= g.submatrix_data[std::size_t(k - 1)])
        ThrowBadInput(name + ": submatrix data entry " + std::to_string(k) +
                      " is not sorted after the one before it");
    }
  }
  for (std::uint32_t j = 0; j < g.mesh_block_count; ++j) {
    for (std::uint64_t k = g.mesh_index[j]; k < g.mesh_index[j + 1]; ++k) {
      const std::uint32_t id = g.mesh_data[std::size_t(k)];
      if (NodeIdMeshBlock(id) != j || NodeIdSubmatrix(id) >= g.submatrix_count)
        ThrowBadInput(name + ": mesh data entry " + std::to_string(k) + " (node id " + detail::Hex64(id) +
                      ") is not a vertex of mesh block " + std::to_string(j) + " with a submatrix below " +
                      std::to_string(g.submatrix_count));
      if (k > g.mesh_index[j] && id <= g.mesh_data[std::size_t(k - 1)])
        ThrowBadInput(name + ": mesh data entry " + std::to_string(k) +
                      " is not sorted after the one before it");
      // Same vertex set: both arrays are duplicate-free and equally long, so it suffices that
      // every mesh-ordered vertex is in its submatrix's (sorted) segment.
      const auto seg = g.SubmatrixVertices(NodeIdSubmatrix(id));
      if (!std::binary_search(seg.begin(), seg.end(), id))
        ThrowBadInput(name + ": mesh data entry " + std::to_string(k) + " (submatrix " +
                      std::to_string(NodeIdSubmatrix(id)) + ", mesh block " + std::to_string(j) +
                      ") is missing from the submatrix data array");
    }
  }
}

// ---------------------------------------------------------------------------------------------
// The file.

namespace {

struct GraphLayout {
  std::uint64_t submatrix_index, submatrix_data, mesh_index, mesh_data, end;
};
GraphLayout Lay(std::uint64_t s, std::uint64_t b, std::uint64_t v) {
  GraphLayout l;
  l.submatrix_index = kGraphHeaderBytes;
  l.submatrix_data = l.submatrix_index + 8 * (s + 1);
  l.mesh_index = AlignUp(l.submatrix_data + 4 * v, 8);
  l.mesh_data = l.mesh_index + 8 * (b + 1);
  l.end = l.mesh_data + 4 * v;
  return l;
}

constexpr std::size_t kGraphHeaderChecksummed = 56;

}  // namespace

std::vector<std::byte> EncodeGraphFile(const Graph& g) {
  ValidateGraph(g, "EncodeGraphFile");
  const GraphLayout l = Lay(g.submatrix_count, g.mesh_block_count, g.vertex_count());
  std::vector<std::byte> out(std::size_t(l.end));
  std::memcpy(out.data(), kGraphMagic, 8);
  Store<std::uint16_t>(out, 8, kGraphVersionMajor);
  Store<std::uint16_t>(out, 10, kGraphVersionMinor);
  Store<std::uint32_t>(out, 12, 0);  // required features
  Store<std::uint32_t>(out, 16, g.submatrix_count);
  Store<std::uint32_t>(out, 20, g.mesh_block_count);
  Store<std::uint64_t>(out, 24, g.vertex_count());
  Store<std::uint64_t>(out, 32, l.end);
  Store<std::uint32_t>(out, 48, 0);  // optional features
  Store<std::uint32_t>(out, 52, 0);  // reserved
  detail::StoreArray(out, std::size_t(l.submatrix_index), g.submatrix_index);
  detail::StoreArray(out, std::size_t(l.submatrix_data), g.submatrix_data);
  detail::StoreArray(out, std::size_t(l.mesh_index), g.mesh_index);
  detail::StoreArray(out, std::size_t(l.mesh_data), g.mesh_data);
  const std::span<const std::byte> all(out);
  Store<std::uint64_t>(out, 40, detail::Checksum64(all.subspan(kGraphHeaderBytes)));
  Store<std::uint64_t>(out, 56, detail::Checksum64(all.first(kGraphHeaderChecksummed)));
  return out;
}

Graph GraphFromMemory(std::span<const std::byte> bytes, const std::string& name) {
  if (bytes.size() < kGraphHeaderBytes)
    ThrowBadInput(name + ": file is " + std::to_string(bytes.size()) +
                  " bytes, smaller than the 64-byte graph header (truncated, or not a graph file)");
  if (std::memcmp(bytes.data(), kGraphMagic, 8) != 0)
    ThrowBadInput(name + ": not an ooc graph file (bad magic at byte offset 0; expected \"OOCGRAPH\")");
  const std::uint16_t major = Load<std::uint16_t>(bytes, 8), minor = Load<std::uint16_t>(bytes, 10);
  if (major > kGraphVersionMajor || major < 1)
    ThrowUnsupported(name + ": graph format version " + std::to_string(major) + "." + std::to_string(minor) +
                     (major < 1 ? " predates this build (min 1.0)"
                                : " is newer than this build (max " + std::to_string(kGraphVersionMajor) +
                                      "." + std::to_string(kGraphVersionMinor) + ")"));
  if (detail::ChecksumMismatch(detail::Checksum64(bytes.first(kGraphHeaderChecksummed)),
                               Load<std::uint64_t>(bytes, 56)))
    ThrowBadInput(name + ": graph header checksum mismatch (header bytes 0..55, checksum at byte offset 56)");
  const std::uint32_t required = Load<std::uint32_t>(bytes, 12);
  if (const std::uint32_t unknown = required & ~kKnownGraphRequiredFeatures) {
    const int bit = std::countr_zero(unknown);
    ThrowUnsupported(name + ": graph file requires feature flag bit " + std::to_string(bit) +
                     " that this build does not know");
  }
  Graph g;
  g.submatrix_count = Load<std::uint32_t>(bytes, 16);
  g.mesh_block_count = Load<std::uint32_t>(bytes, 20);
  const std::uint64_t v = Load<std::uint64_t>(bytes, 24);
  const std::uint64_t file_bytes = Load<std::uint64_t>(bytes, 32);
  if (g.submatrix_count > kMaxSubmatrices || g.mesh_block_count > kMaxMeshBlocks)
    ThrowBadInput(name + ": graph header gives " + std::to_string(g.submatrix_count) + " submatrices and " +
                  std::to_string(g.mesh_block_count) +
                  " mesh blocks, more than node ids hold (byte offset 16)");
  if (v > std::uint64_t(g.submatrix_count) * g.mesh_block_count)
    ThrowBadInput(name + ": graph header gives " + std::to_string(v) +
                  " vertices, more than submatrices x mesh blocks");
  // With the counts bounded above, the layout cannot overflow.
  const GraphLayout l = Lay(g.submatrix_count, g.mesh_block_count, v);
  if (file_bytes != l.end)
    ThrowBadInput(name + ": graph header gives a file size of " + std::to_string(file_bytes) +
                  " bytes, its counts need " + std::to_string(l.end));
  if (bytes.size() < file_bytes)
    ThrowBadInput(name + ": graph file is truncated: the header says " + std::to_string(file_bytes) +
                  " bytes, the file has " + std::to_string(bytes.size()));
  if (bytes.size() > file_bytes)
    ThrowBadInput(name + ": graph file has " + std::to_string(bytes.size() - file_bytes) +
                  " unexpected trailing bytes after byte offset " + std::to_string(file_bytes));
  if (detail::ChecksumMismatch(detail::Checksum64(bytes.subspan(kGraphHeaderBytes)),
                               Load<std::uint64_t>(bytes, 40)))
    ThrowBadInput(name + ": graph data checksum mismatch (bytes 64.." + std::to_string(file_bytes) + ")");
  g.submatrix_index =
      detail::LoadArray<std::uint64_t>(bytes, std::size_t(l.submatrix_index), g.submatrix_count + 1u);
  g.submatrix_data = detail::LoadArray<std::uint32_t>(bytes, std::size_t(l.submatrix_data), std::size_t(v));
  g.mesh_index = detail::LoadArray<std::uint64_t>(bytes, std::size_t(l.mesh_index), g.mesh_block_count + 1u);
  g.mesh_data = detail::LoadArray<std::uint32_t>(bytes, std::size_t(l.mesh_data), std::size_t(v));
  ValidateGraph(g, name);
  return g;
}

Graph ReadGraphFile(const std::filesystem::path& path) {
  const BeneathFile f = OpenRegular(path);  // non-blocking: a FIFO is refused, not waited on
  if (!f.fd) ThrowBadInput(path.string() + ": cannot open graph file: " + f.detail);
  return ReadGraphFd(f.fd.get(), path.string());
}

Graph ReadGraphFd(int fd, const std::string& name) {
  struct stat st {};
  if (::fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) ThrowBadInput(name + ": not a regular file");
  std::vector<std::byte> bytes(std::size_t(st.st_size));
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::pread(fd, bytes.data() + done, bytes.size() - done, off_t(done));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0)
      ThrowBadInput(name + ": read at byte offset " + std::to_string(done) +
                    " failed: " + (n < 0 ? detail::ErrnoText(errno) : std::string("unexpected end of file")));
    done += std::size_t(n);
  }
  return GraphFromMemory(bytes, name);
}

void WriteGraphFile(const Graph& graph, const std::filesystem::path& path) {
  const std::vector<std::byte> bytes = EncodeGraphFile(graph);
  std::filesystem::path temp = path;
  temp += ".tmp-" + std::to_string(::getpid());
  CheckRegularOutput(path, "graph file");
  const int fd = ::open(temp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) ThrowWriteFailure(temp.string() + ": cannot create graph file: " + detail::ErrnoText(errno));
  auto fail = [&](const std::string& what, int err) {
    ::close(fd);
    ::unlink(temp.c_str());
    ThrowWriteFailure(temp.string() + ": " + what + " failed: " + detail::ErrnoText(err));
  };
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) fail("write at byte offset " + std::to_string(done), n < 0 ? errno : EIO);
    done += std::size_t(n);
  }
  if (::fsync(fd) != 0) fail("fsync", errno);
  if (::close(fd) != 0) {
    const int err = errno;
    ::unlink(temp.c_str());
    ThrowWriteFailure(temp.string() + ": close failed: " + detail::ErrnoText(err));
  }
  std::error_code ec;
  std::filesystem::rename(temp, path, ec);
  if (ec) {
    ::unlink(temp.c_str());
    ThrowWriteFailure(path.string() + ": renaming " + temp.string() + " failed: " + ec.message());
  }
}

}  // namespace ooc
