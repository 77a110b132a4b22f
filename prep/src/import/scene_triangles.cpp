// The two homes of a Scene's triangles (scene.h): in memory, or a SceneTriangleFile written by
// the streaming import and read back front to back (OUTOFCORESORTTRIANGLES) or by
// index (the hits of primary visibility and of the light paths).
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <string>

#include "ooc/format/error.h"
#include "ooc/prep/import/scene.h"

namespace ooc::prep {
namespace {

constexpr std::size_t kBufferTriangles = (std::size_t(1) << 20) / sizeof(SceneTriangle);

// Reads exactly n bytes at offset; false at a short read (end of file).
bool PreadAll(int fd, void* dst, std::size_t n, std::uint64_t offset, int* error) {
  auto* out = static_cast<unsigned char*>(dst);
  std::size_t done = 0;
  while (done < n) {
    const ssize_t got = ::pread(fd, out + done, n - done, off_t(offset + done));
    if (got < 0 && errno == EINTR) continue;
    if (got <= 0) {
      *error = got < 0 ? errno : 0;
      return false;
    }
    done += std::size_t(got);
  }
  return true;
}

}  // namespace

SceneTriangleFile::SceneTriangleFile(std::filesystem::path path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
  if (fd_ < 0)
    ThrowWriteFailure(path_.string() + ": cannot create the triangle file: " + std::strerror(errno));
  buffer_.reserve(kBufferTriangles);
}

SceneTriangleFile::~SceneTriangleFile() {
  if (fd_ >= 0) ::close(fd_);
  std::error_code ec;
  std::filesystem::remove(path_, ec);
}

void SceneTriangleFile::Append(const SceneTriangle& t, bool emissive) {
  OOC_CHECK(writing_);
  for (const glm::vec3& p : t.p) {
    const float v[3] = {p.x, p.y, p.z};
    bounds_.Extend(v);
  }
  if (t.material >= material_triangles_.size()) material_triangles_.resize(std::size_t(t.material) + 1, 0);
  ++material_triangles_[t.material];
  if (emissive) emissive_.push_back({count_, t});
  buffer_.push_back(t);
  ++count_;
  if (buffer_.size() == kBufferTriangles) Flush();
}

void SceneTriangleFile::Flush() {
  const auto* bytes = reinterpret_cast<const unsigned char*>(buffer_.data());
  const std::size_t n = buffer_.size() * sizeof(SceneTriangle);
  const std::uint64_t offset = (count_ - buffer_.size()) * sizeof(SceneTriangle);
  std::size_t done = 0;
  while (done < n) {
    const ssize_t put = ::pwrite(fd_, bytes + done, n - done, off_t(offset + done));
    if (put < 0 && errno == EINTR) continue;
    if (put <= 0)
      ThrowWriteFailure(path_.string() + ": cannot write the triangle file at byte offset " +
                        std::to_string(offset + done) + ": " +
                        (put < 0 ? std::strerror(errno) : "no space written"));
    done += std::size_t(put);
  }
  buffer_.clear();
}

void SceneTriangleFile::FinishWriting() {
  if (!writing_) return;
  Flush();
  writing_ = false;
  std::vector<SceneTriangle>().swap(buffer_);
}

SceneTriangle SceneTriangleFile::Read(std::uint64_t index) const {
  OOC_CHECK(!writing_ && index < count_);
  SceneTriangle t;
  const std::uint64_t offset = index * sizeof(SceneTriangle);
  int error = 0;
  if (!PreadAll(fd_, &t, sizeof t, offset, &error))
    ThrowBadInput(path_.string() + ": cannot read triangle " + std::to_string(index) +
                  " back at byte offset " + std::to_string(offset) + " (" +
                  (error ? std::strerror(error) : "end of file") + ")");
  return t;
}

void SceneTriangleFile::ReadSorted(std::span<const std::uint64_t> indices,
                                   std::span<SceneTriangle> out) const {
  OOC_CHECK(!writing_ && indices.size() == out.size());
  constexpr std::uint64_t kGap = 64;  // triangles read through between two wanted ones
  std::vector<SceneTriangle> run;
  for (std::size_t k = 0; k < indices.size();) {
    std::size_t end = k + 1;
    while (end < indices.size() && indices[end] - indices[end - 1] <= kGap) ++end;
    const std::uint64_t first = indices[k], last = indices[end - 1];
    OOC_CHECK(first <= last && last < count_);
    run.resize(std::size_t(last - first + 1));
    const std::uint64_t offset = first * sizeof(SceneTriangle);
    int error = 0;
    if (!PreadAll(fd_, run.data(), run.size() * sizeof(SceneTriangle), offset, &error))
      ThrowBadInput(path_.string() + ": cannot read triangles " + std::to_string(first) + ".." +
                    std::to_string(last) + " back at byte offset " + std::to_string(offset) + " (" +
                    (error ? std::strerror(error) : "end of file") + ")");
    for (; k < end; ++k) out[k] = run[std::size_t(indices[k] - first)];
  }
}

void SceneTriangleFile::Scan(const std::function<void(std::uint64_t, const SceneTriangle&)>& fn) const {
  OOC_CHECK(!writing_);
  std::vector<SceneTriangle> buffer(std::min<std::uint64_t>(count_, kBufferTriangles));
  for (std::uint64_t first = 0; first < count_; first += buffer.size()) {
    const std::size_t n = std::size_t(std::min<std::uint64_t>(buffer.size(), count_ - first));
    const std::uint64_t offset = first * sizeof(SceneTriangle);
    int error = 0;
    if (!PreadAll(fd_, buffer.data(), n * sizeof(SceneTriangle), offset, &error))
      ThrowBadInput(path_.string() + ": cannot read triangles " + std::to_string(first) + ".." +
                    std::to_string(first + n - 1) + " back at byte offset " + std::to_string(offset) + " (" +
                    (error ? std::strerror(error) : "end of file") + ")");
    for (std::size_t i = 0; i < n; ++i) fn(first + i, buffer[i]);
  }
}

// ---------------------------------------------------------------------------------------------
SceneTriangle Scene::triangle(std::uint64_t index) const {
  if (streamed()) return triangle_file->Read(index);
  OOC_CHECK(index < triangles.size());
  return triangles[std::size_t(index)];
}

void Scene::ReadTriangles(std::span<const std::uint64_t> indices, std::span<SceneTriangle> out) const {
  if (streamed()) return triangle_file->ReadSorted(indices, out);
  OOC_CHECK(indices.size() == out.size());
  for (std::size_t k = 0; k < indices.size(); ++k) out[k] = triangle(indices[k]);
}

void Scene::ForEachTriangle(const std::function<void(std::uint64_t, const SceneTriangle&)>& fn) const {
  if (streamed()) return triangle_file->Scan(fn);
  for (std::size_t i = 0; i < triangles.size(); ++i) fn(i, triangles[i]);
}

Bounds3 Scene::TriangleBounds() const {
  if (streamed()) return triangle_file->bounds();
  // The same Extend order as SceneTriangleFile::Append, so both give the same floats.
  Bounds3 b;
  for (const SceneTriangle& t : triangles)
    for (const glm::vec3& p : t.p) {
      const float v[3] = {p.x, p.y, p.z};
      b.Extend(v);
    }
  return b;
}

std::vector<std::uint64_t> Scene::MaterialTriangleCounts() const {
  std::vector<std::uint64_t> counts(materials.size(), 0);
  if (streamed()) {
    const auto& used = triangle_file->material_triangles();
    for (std::size_t m = 0; m < std::min(used.size(), counts.size()); ++m) counts[m] = used[m];
    return counts;
  }
  for (const SceneTriangle& t : triangles)
    if (t.material < counts.size()) ++counts[t.material];
  return counts;
}

std::vector<IndexedTriangle> Scene::EmissiveTriangles() const {
  if (streamed()) return triangle_file->emissive();
  std::vector<IndexedTriangle> out;
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    const SceneTriangle& t = triangles[i];
    if (t.material >= materials.size())
      ThrowBadInput("scene triangle " + std::to_string(i) + " names material " + std::to_string(t.material) +
                    " of " + std::to_string(materials.size()));
    if (materials[t.material].flags & layout::kMaterialEmissive) out.push_back({i, t});
  }
  return out;
}

}  // namespace ooc::prep
