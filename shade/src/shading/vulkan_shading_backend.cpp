// The Vulkan ShadingBackend: block uploads, per-submatrix state and the shading kernels' dispatches.
#include "ooc/shade/shading/vulkan_shading_backend.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <functional>
#include <future>
#include <string>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/footprint.h"
#include "ooc/format/layout.h"
#include "ooc/shade/shading/bvh4.h"
#include "shading_layout.glsl"
#include "visibility_layout.glsl"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> lightcuts_spirv;
extern const std::span<const std::uint32_t> lightcuts_glossy_spirv;
extern const std::span<const std::uint32_t> cut_visibility_spirv;
extern const std::span<const std::uint32_t> cut_visibility_glossy_spirv;
extern const std::span<const std::uint32_t> integrate_spirv;
extern const std::span<const std::uint32_t> integrate_glossy_spirv;
}  // namespace ooc::shaders

namespace ooc::shade {
namespace {

constexpr std::uint32_t kShadingBindings = 12;

// Every kernel reads the samples, the materials and the light block (bindings 0-2) and the
// samples' texture colours (11) as texel buffers; VISIBILITYTEST also the mesh block's nodes,
// refs and triangles (bindings 5-7, bvh_traverse.glsl's OOC_BVH_TEXEL_BUFFERS) and chunk records
// (8), which the other kernels leave unbound.
constexpr std::uint32_t kLightTexelBindings = (1u << 0) | (1u << 1) | (1u << 2) | (1u << 11);
// shading_common.glsl's kTextures and kCutBitsState, integrate_kernel.glsl's kErrorBoundKernel
// and lights.glsl's kOrientedEmitters and kCompactLights specialization constants.
constexpr std::uint32_t kTexturesConstant = 2;
constexpr std::uint32_t kCutBitsConstant = 3;
constexpr std::uint32_t kErrorBoundConstant = 4;
constexpr std::uint32_t kOrientedEmittersConstant = 5;
constexpr std::uint32_t kCompactLightsConstant = 6;
constexpr std::uint32_t kMeshTexelBindings = (1u << 5) | (1u << 6) | (1u << 7) | (1u << 8);

ComputePipelineDesc Desc(const char* name, std::span<const std::uint32_t> spirv, bool textures, bool cut_bits,
                         bool oriented, bool compact, std::uint32_t texel_mask = kLightTexelBindings) {
  ComputePipelineDesc d;
  d.name = name;
  d.spirv = spirv;
  d.storage_buffer_count = kShadingBindings;
  d.texel_buffer_mask = texel_mask;
  d.push_constant_bytes = sizeof(layout::ShadingParams);
  // Only set for a textured view, so an untextured scene's pipelines are specialized exactly as
  // before textures existed.
  if (textures) d.specialization[kTexturesConstant] = 1u;
  // Without recomputed cuts the kernels' occlusion-bit paths are compiled out.
  d.specialization[kCutBitsConstant] = cut_bits ? 1u : 0u;
  // Without spot and directional VPLs in the light block, their code is compiled out.
  d.specialization[kOrientedEmittersConstant] = oriented ? 1u : 0u;
  if (compact) d.specialization[kCompactLightsConstant] = 1u;  // format 1.5's light blocks
  return d;
}

static_assert(layout::kMaxCutCapacity == kMaxCutSizeLimit, "prep's --max-cut limit is the kernels' capacity");

// The largest cut capacity of the passes: the kernels' cut arrays (kCutArraySize).
std::uint32_t CutArraySize(std::span<const ShadingPass> passes) {
  std::uint32_t size = 1;
  for (const ShadingPass& pass : passes) size = std::max(size, pass.cut_capacity);
  if (size > layout::kMaxCutCapacity)
    ThrowResourceLimit("a cut capacity of " + std::to_string(size) + " entries exceeds the kernels' " +
                       std::to_string(layout::kMaxCutCapacity));
  return size;
}

// SAMPLELIGHTCUTS with its working arrays sized for the largest cut a pass keeps; with the
// per-sample VISIBILITYTEST, whose loop stops at a cut's first kNoLight as INTEGRATE's does, it
// writes each cut only up to that terminator.
ComputePipelineDesc LightcutsDesc(bool glossy, bool textures, bool cut_bits, bool oriented, bool compact,
                                  bool per_sample, std::span<const ShadingPass> passes) {
  ComputePipelineDesc d =
      Desc("lightcuts", glossy ? shaders::lightcuts_glossy_spirv : shaders::lightcuts_spirv, textures,
           cut_bits, oriented, compact);
  d.specialization[0] = per_sample ? 1u : 0u;  // kTerminatedCuts
  d.specialization[1] = CutArraySize(passes);  // kCutArraySize
  return d;
}

ComputePipelineDesc VisibilityDesc(bool glossy, bool textures, bool cut_bits, bool oriented, bool compact,
                                   bool per_sample, std::span<const ShadingPass> passes) {
  ComputePipelineDesc d =
      Desc("cut_visibility", glossy ? shaders::cut_visibility_glossy_spirv : shaders::cut_visibility_spirv,
           textures, cut_bits, oriented, compact, kLightTexelBindings | kMeshTexelBindings);
  d.specialization[0] = per_sample ? 1u : 0u;                  // kSampleLoop
  if (per_sample) d.specialization[1] = CutArraySize(passes);  // kCutArraySize, the loop's entry list
  return d;
}

ComputePipelineDesc IntegrateDesc(bool glossy, bool textures, bool cut_bits, bool oriented, bool compact,
                                  bool error_bound) {
  ComputePipelineDesc d =
      Desc("integrate", glossy ? shaders::integrate_glossy_spirv : shaders::integrate_spirv, textures,
           cut_bits, oriented, compact);
  d.specialization[kErrorBoundConstant] = error_bound ? 1u : 0u;
  return d;
}

// The grid's workgroups as consecutive dispatches (ShadingParams::group_offset), each submitted
// and waited for, with between_slices called after each (after all but the last when
// `keep_last`: that one goes with the vertex's own submission). The first slice is small, the
// next ones sized from the rate measured so far to take about kSliceSeconds. The kernels do the
// same work as in one dispatch, each invocation its own samples, so the image is the same.
void DispatchInSlices(const VulkanContext& context, ComputeBatch& batch, const ComputePipeline& pipeline,
                      std::span<const BufferBinding> bindings, layout::ShadingParams p,
                      const WorkgroupGrid& grid, std::span<const SemaphoreWait> waits,
                      const std::function<void()>& between_slices, bool keep_last) {
  constexpr double kSliceSeconds = 0.1;
  const std::uint32_t max_x = context.properties().limits.maxComputeWorkGroupCount[0];
  const std::uint32_t total = grid.x * grid.y;
  std::uint32_t done = 0, slice = 4;
  double seconds = 0;
  while (done < total) {
    const std::uint32_t n = std::min({slice, total - done, max_x});
    WorkgroupGrid part = grid;
    part.x = n;
    part.y = 1;
    p.group_offset = done;
    batch.Dispatch(pipeline, bindings, p, part);
    batch.ComputeBarrier();
    done += n;
    if (done == total && keep_last) break;
    const auto t0 = std::chrono::steady_clock::now();
    batch.SubmitAndWait(waits);
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    between_slices();
    const double rate = double(done) / std::max(seconds, 1e-6);  // workgroups per second
    slice = std::uint32_t(std::clamp(rate * kSliceSeconds, 1.0, 1e9));
  }
}

}  // namespace

// A block as prepared for upload (PrepareBlock): what the host block cache keeps.
struct PreparedBlock {
  std::vector<std::byte> words;  // light block: its payload, verified (the words the kernels read)
  // Mesh block: verified, decoded and repacked into the four arrays the kernels bind.
  std::vector<layout::BvhNode> nodes;    // kBvhWidth 2: the chunks' nodes as the archive has them
  std::vector<layout::Bvh4Node> nodes4;  // kBvhWidth 4: collapsed (CollapseToBvh4)
  std::vector<std::uint32_t> refs;
  std::vector<layout::Triangle> triangles;
  std::vector<layout::MeshChunkRecord> records;
  bool oriented_emitters = false;  // light block: it has spot or directional VPLs (lights.glsl)
};

// A block in core: its load (a read from disk, or the host cache's prepared copy), then its
// device buffers.
struct VulkanShadingBackend::Resident {
  BlockId id;
  std::uint32_t host_key = 0;        // HostBlockKey
  std::vector<std::size_t> entries;  // archive chunks: one light block, or a mesh block's geometry chunks
  std::vector<std::vector<std::byte>> host;  // one payload per entry, as read
  // Built on the I/O thread once every read is in (PrepareBlock); or the cache's, on a hit.
  std::shared_ptr<PreparedBlock> built;
  std::shared_ptr<const PreparedBlock> prepared;
  bool deferred = false;  // the host cache had no room yet: the read starts at a later upload
  std::uint64_t bytes_read = 0;
  std::size_t pending = 0;  // reads not completed; touched only by the (one) I/O thread after BeginLoad
  std::exception_ptr error;
  std::promise<void> ready_promise;
  std::future<void> ready;
  bool uploaded = false;
  std::uint64_t upload_value = 0;
  // Light block: its words. Mesh block: nodes, refs, triangles, chunk records.
  Buffer words, nodes_buf, refs_buf, triangles_buf, chunks_buf;
  BufferView words_view, nodes_view, refs_view, triangles_view, chunks_view;  // before the buffers
  std::uint32_t chunk_count = 0;
  bool oriented_emitters = false;  // light block: PreparedBlock::oriented_emitters
};

// SAMPLELIGHTCUTS, VISIBILITYTEST and INTEGRATE as one render specializes them. VISIBILITYTEST
// (the largest) compiles on a second thread while this one compiles the other two: a driver
// compiles a pipeline on the thread that creates it, and on lavapipe the three compiles were
// most of a small render's setup (0.5, 0.7 and 0.08 s one after the other at load 11).
struct VulkanShadingBackend::Kernels {
  Kernels(const ShadingSetup& s, bool per_sample, bool oriented, bool compact) {
    const bool textures = s.texture_color != nullptr, cut_bits = s.cut_scratch != nullptr;
    // The future's destructor waits for the thread, also when a compile below throws.
    std::future<std::unique_ptr<ComputePipeline>> visibility_job = std::async(std::launch::async, [&] {
      return std::make_unique<ComputePipeline>(
          *s.context, VisibilityDesc(s.glossy, textures, cut_bits, oriented, compact, per_sample, s.passes));
    });
    lightcuts_pipeline = std::make_unique<ComputePipeline>(
        *s.context, LightcutsDesc(s.glossy, textures, cut_bits, oriented, compact, per_sample, s.passes));
    integrate_pipeline = std::make_unique<ComputePipeline>(
        *s.context, IntegrateDesc(s.glossy, textures, cut_bits, oriented, compact, s.error_bound));
    visibility_pipeline = visibility_job.get();
  }
  const ComputePipeline& lightcuts() const { return *lightcuts_pipeline; }
  const ComputePipeline& visibility() const { return *visibility_pipeline; }
  const ComputePipeline& integrate() const { return *integrate_pipeline; }

 private:
  std::unique_ptr<ComputePipeline> lightcuts_pipeline, visibility_pipeline, integrate_pipeline;
};

const VulkanShadingBackend::Kernels& VulkanShadingBackend::KernelsFor(bool oriented_emitters) {
  if (!oriented_emitters) return *kernels_;
  if (!oriented_kernels_)
    oriented_kernels_ = std::make_unique<Kernels>(setup_, visibility_per_sample_, true, compact_lights_);
  return *oriented_kernels_;
}

namespace {

// The bytes of a prepared block's arrays.
std::uint64_t PreparedBytes(const PreparedBlock& b) {
  return b.words.size() + b.nodes.size() * sizeof(layout::BvhNode) +
         b.nodes4.size() * sizeof(layout::Bvh4Node) + b.refs.size() * 4 +
         b.triangles.size() * sizeof(layout::Triangle) + b.records.size() * sizeof(layout::MeshChunkRecord);
}

}  // namespace

struct VulkanShadingBackend::State {
  Buffer cuts;
};

static_assert(kFootprintMeshChunkRecordBytes == sizeof(layout::MeshChunkRecord));

std::uint64_t LightBlockDeviceBytes(const ArchiveReader& archive, std::size_t entry, std::uint64_t slack) {
  return LightBlockBytesOnDevice(archive.PayloadBytes(entry), slack);
}

std::uint64_t MeshBlockDeviceBytes(const ArchiveReader& archive,
                                   std::span<const std::size_t> geometry_entries, std::uint64_t slack) {
  // The block's node, ref and triangle arrays together are smaller than the chunks' payloads
  // (which hold them plus a header and padding; with kBvhWidth 4, the collapsed nodes take at
  // most 64 B more than the binary ones, within the header's padding: CollapseToBvh4, checked in
  // PrepareBlock); one record of 48 B per chunk; four buffers.
  std::uint64_t payloads = 0;
  for (std::size_t e : geometry_entries) payloads += archive.PayloadBytes(e);
  return MeshBlockBytesOnDevice(payloads, geometry_entries.size(), slack);
}

std::vector<HostBlockCost> HostBlockCosts(const ArchiveReader& archive,
                                          std::span<const std::size_t> light_block_entry,
                                          std::span<const std::vector<std::size_t>> mesh_block_entries) {
  std::vector<HostBlockCost> costs;
  costs.reserve(light_block_entry.size() + mesh_block_entries.size());
  for (std::size_t e : light_block_entry) {
    // The verified payload is the prepared block (PreparedBlock::words): no second copy.
    const std::uint64_t read = archive.PayloadBytes(e);
    costs.push_back({read, read, read});
  }
  for (const std::vector<std::size_t>& entries : mesh_block_entries) {
    std::uint64_t read = 0;
    for (std::size_t e : entries) read += archive.PayloadBytes(e);
    // The arrays are built while the payloads are still in memory (each payload is let go once
    // its chunk is repacked, so this bounds the peak).
    const std::uint64_t kept = MeshBlockDeviceBytes(archive, entries, 0);
    costs.push_back({read, kept, read + kept});
  }
  return costs;
}

std::uint32_t CutEntryBytes(std::uint32_t light_block_leaves) {
  return light_block_leaves <= layout::kNarrowCutMaxLeaves ? 2 : 4;
}

std::uint64_t PassStateBytes(std::uint32_t sample_count, std::uint32_t cut_capacity,
                             std::uint32_t entry_bytes, std::uint64_t slack) {
  return CutStateBytesOnDevice(sample_count, cut_capacity, entry_bytes, slack);
}

std::uint64_t CutBitsStateBytes(std::uint32_t sample_count, std::uint32_t cut_capacity, std::uint64_t slack) {
  const std::uint64_t words =
      (std::uint64_t(cut_capacity) + layout::kCutBitsPerWord - 1) / layout::kCutBitsPerWord;
  return std::uint64_t(sample_count) * words * 4 + slack;
}

std::uint32_t PassCutCapacity(bool exact, std::uint32_t exact_count, std::uint32_t light_block_leaves,
                              std::uint32_t max_cut, std::uint32_t entry_bytes) {
  const std::uint32_t capacity =
      std::max<std::uint32_t>(1, exact ? exact_count : std::min(light_block_leaves, max_cut));
  return entry_bytes == 2 ? capacity + (capacity & 1u) : capacity;
}

VulkanShadingBackend::VulkanShadingBackend(ShadingSetup setup)
    : setup_(std::move(setup)),
      uploader_(*setup_.context, *setup_.budget),
      host_cache_(HostBlockCosts(*setup_.archive, setup_.light_block_entry, setup_.mesh_block_entries),
                  setup_.host_cache_bytes, setup_.host_eviction),
      light_blocks_(std::uint32_t(setup_.light_block_entry.size())),
      visibility_per_sample_(setup_.visibility_per_sample.value_or(setup_.context->properties().deviceType ==
                                                                   VK_PHYSICAL_DEVICE_TYPE_CPU)),
      compact_lights_((setup_.archive->header().required_features & kFeatureCompactLightBlocks) != 0),
      kernels_(std::make_unique<Kernels>(setup_, visibility_per_sample_, false, compact_lights_)),
      batch_(*setup_.context),
      timer_(*setup_.context),
      dummy_(*setup_.context, *setup_.budget, 256, BufferKind::kStorage, "unbound binding"),
      work_(*setup_.context, *setup_.budget, 2 * 4 * layout::kWorkCounterCount, BufferKind::kStorage,
            "work counters"),
      samples_view_(*setup_.context, *setup_.samples, VK_FORMAT_R32G32B32A32_SFLOAT, 16),
      materials_view_(*setup_.context, *setup_.materials, VK_FORMAT_R32G32B32A32_SFLOAT, 16),
      texture_color_view_(*setup_.context, setup_.texture_color ? *setup_.texture_color : dummy_,
                          VK_FORMAT_R32_UINT, 4) {
  // Through the reader's descriptor: the file it validated, even if the path changed since.
  file_ = setup_.archive->fd() >= 0 ? io_.OpenFd(setup_.archive->fd(), setup_.archive->name())
                                    : io_.OpenFile(setup_.archive->name());
  batch_.SetTimer(&timer_);
  batch_.Fill(work_, 0);  // recorded ahead of the first vertex's kernels
}

VulkanShadingBackend::~VulkanShadingBackend() {
  // Reads in flight write into Resident::host; let them finish before the blocks go.
  io_.Drain();
}

VulkanShadingBackend::Resident& VulkanShadingBackend::Block(BlockId b) {
  auto it = blocks_.find(graph_->BlockKey(b));
  OOC_CHECK(it != blocks_.end());
  return *it->second;
}

void VulkanShadingBackend::PrepareBlock(Resident& r) const {
  // Runs on the I/O thread, so checksumming, decoding and repacking a block overlap the kernels
  // of the vertex being visited instead of delaying the scheduler thread.
  const auto start = std::chrono::steady_clock::now();
  struct Timed {
    std::chrono::steady_clock::time_point start;
    double& total;
    ~Timed() { total += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count(); }
  } timed{start, prepare_s_};
  for (std::size_t k = 0; k < r.entries.size(); ++k) {
    setup_.archive->VerifyPayload(r.entries[k], r.host[k]);
    r.bytes_read += r.host[k].size();
  }
  auto out = std::make_shared<PreparedBlock>();
  if (r.id.kind == BlockKind::kLight) {
    // The decoder validates every offset and child reference, so the kernels can trust it.
    const std::string where = setup_.archive->Where(r.entries[0]);
    const LightTree t = DecodeLightTree(r.host[0], where);
    // The kernels are specialized for one layout: the archive's (required feature bit 3).
    const bool compact = (DecodeLightTreeHeader(r.host[0], where).flags & layout::kLightTreeCompact) != 0;
    if (compact != compact_lights_)
      ThrowBadInput(where + ": a " + (compact ? "compact" : "full") +
                    " light block in an archive whose light blocks are " +
                    (compact_lights_ ? "compact (required feature bit 3)"
                                     : "in the full layout (no required feature bit 3)"));
    // The passes were sized from the archive index's leaf count (exact passes' leaf ranges,
    // cut capacities): a tree that disagrees would make the kernels read past its arrays.
    const std::uint64_t indexed = setup_.archive->entry(r.entries[0]).item_count;
    if (t.leaf_count() != indexed)
      ThrowBadInput(where + ": the light tree has " + std::to_string(t.leaf_count()) +
                    " leaves, the archive index says " + std::to_string(indexed));
    // The state's cut words keep kCutOccludedBit free of node indices (shading_layout.glsl).
    if (t.leaf_count() >= layout::kCutOccludedBit || t.internal_count() >= layout::kCutOccludedBit)
      ThrowUnsupported(where + ": light block of " + std::to_string(t.leaf_count()) +
                       " leaves; at most 2^30 - 1 are supported");
    // Narrow entries (chosen from the leaf count) hold 14-bit node indices too.
    if (t.leaf_count() <= layout::kNarrowCutMaxLeaves && t.internal_count() > layout::kNarrowCutMaxLeaves)
      ThrowBadInput(where + ": the light tree has " + std::to_string(t.internal_count()) +
                    " internal nodes for " + std::to_string(t.leaf_count()) + " leaves");
    // Spot (normal code x >= 2) and directional (x <= -2) VPLs need the kernels' full
    // contribution code; a block without them gets the kernels compiled without it.
    for (std::size_t i = 0; i < t.leaf_normal.size(); i += 3)
      if (t.leaf_normal[i] >= 2.0f || t.leaf_normal[i] <= -2.0f) out->oriented_emitters = true;
    out->words = std::move(r.host[0]);
    r.host.clear();
    r.built = std::move(out);
    return;
  }
  PreparedBlock& b = *out;
  for (std::size_t k = 0; k < r.entries.size(); ++k) {
    const std::string where = setup_.archive->Where(r.entries[k]);
    const GeometryChunk c = DecodeGeometryChunk(r.host[k], where);
    layout::MeshChunkRecord rec{};
    if (layout::kBvhWidth == 4) {
      const std::vector<layout::Bvh4Node> wide = CollapseToBvh4(c.nodes, where);
      rec.node_count = std::uint32_t(wide.size());
      rec.node_base = std::uint32_t(b.nodes4.size());
      b.nodes4.insert(b.nodes4.end(), wide.begin(), wide.end());
    } else {
      rec.node_count = std::uint32_t(c.nodes.size());
      rec.node_base = std::uint32_t(b.nodes.size());
      b.nodes.insert(b.nodes.end(), c.nodes.begin(), c.nodes.end());
    }
    rec.ref_base = std::uint32_t(b.refs.size());
    rec.triangle_base = std::uint32_t(b.triangles.size());
    for (int a = 0; a < 3; ++a) {
      rec.lo[a] = c.bounds.lo[a];
      rec.hi[a] = c.bounds.hi[a];
    }
    b.records.push_back(rec);
    b.refs.insert(b.refs.end(), c.refs.begin(), c.refs.end());
    b.triangles.insert(b.triangles.end(), c.triangles.begin(), c.triangles.end());
    // The payload is done with: what the chunk held now lives in the arrays.
    r.host[k] = {};
  }
  // What the travel graph accounted for the block (MeshBlockDeviceBytes without its slack)
  // holds what the buffers below take, and so does the host cache's kept_bytes.
  OOC_CHECK(PreparedBytes(b) <= MeshBlockDeviceBytes(*setup_.archive, r.entries, 0));
  // No growth slack kept where the cache holds the arrays for long.
  b.nodes.shrink_to_fit();
  b.nodes4.shrink_to_fit();
  b.refs.shrink_to_fit();
  b.triangles.shrink_to_fit();
  b.records.shrink_to_fit();
  r.host.clear();
  r.host.shrink_to_fit();
  r.built = std::move(out);
}

void VulkanShadingBackend::StartRead(Resident& r) {
  // ASYNCHRONOUSLYLOADBLOCK: the I/O thread reads the payloads while kernels run; the last
  // read's callback prepares the block there too. Callbacks run one at a time on that thread.
  r.host.resize(r.entries.size());
  r.pending = r.entries.size();
  auto finish = [this, &r]() {
    if (!r.error) {
      try {
        PrepareBlock(r);
      } catch (...) {
        r.error = std::current_exception();
      }
    }
    if (r.error) {
      r.ready_promise.set_exception(r.error);
    } else {
      r.ready_promise.set_value();
    }
  };
  if (r.entries.empty()) {
    finish();
    return;
  }
  for (std::size_t k = 0; k < r.entries.size(); ++k) {
    const std::size_t e = r.entries[k];
    r.host[k].resize(setup_.archive->PayloadBytes(e));
    io_.ReadThen(file_, setup_.archive->PayloadOffset(e), r.host[k].size(), r.host[k].data(),
                 [&r, finish](std::exception_ptr error) {
                   if (error && !r.error) r.error = error;
                   if (--r.pending == 0) finish();
                 });
  }
}

void VulkanShadingBackend::StartFromCache(Resident& r) {
  r.prepared = std::static_pointer_cast<const PreparedBlock>(host_cache_.Data(r.host_key));
  OOC_CHECK(r.prepared != nullptr);
  r.ready_promise.set_value();
}

std::uint64_t VulkanShadingBackend::BeginLoad(BlockId b, std::uint64_t /*bytes*/) {
  OOC_CHECK(graph_ != nullptr);
  auto owned = std::make_unique<Resident>();
  Resident& r = *owned;
  r.id = b;
  r.host_key = HostBlockKey(b, light_blocks_);
  if (b.kind == BlockKind::kLight) {
    r.entries = {setup_.light_block_entry[b.index]};
  } else {
    r.entries = setup_.mesh_block_entries[b.index];
  }
  r.ready = r.ready_promise.get_future();
  const std::uint32_t key = graph_->BlockKey(b);
  blocks_[key] = std::move(owned);
  // The host level first: a block it keeps is neither read nor prepared again.
  switch (host_cache_.Request(r.host_key)) {
    case HostBlockCache::Outcome::kHit:
      StartFromCache(r);
      break;
    case HostBlockCache::Outcome::kRead:
      StartRead(r);
      break;
    case HostBlockCache::Outcome::kDeferred:
      r.deferred = true;  // started by the upload that makes room (WaitLoaded)
      break;
  }
  return key;
}

void VulkanShadingBackend::WaitLoaded(BlockId b) {
  Resident& r = Block(b);
  if (r.uploaded) return;
  // The loads begun before this one have been uploaded (the scheduler waits in path order), so
  // the host cache started it when they completed.
  OOC_CHECK(!r.deferred);
  r.ready.get();  // rethrows the read's or the decoder's ooc::Error
  bytes_read_ += r.bytes_read;
  if (r.built) r.prepared = std::move(r.built);
  const PreparedBlock& pb = *r.prepared;
  const VulkanContext& ctx = *setup_.context;
  DeviceBudget& budget = *setup_.budget;
  if (b.kind == BlockKind::kLight) {
    r.words = Buffer(ctx, budget, pb.words.size(), BufferKind::kStorage, "light block");
    r.upload_value = uploader_.Upload(r.words, 0, std::span<const std::byte>(pb.words));
    r.words_view = BufferView(ctx, r.words, VK_FORMAT_R32_UINT, 4);
    r.oriented_emitters = pb.oriented_emitters;
  } else {
    r.chunk_count = std::uint32_t(pb.records.size());
    const std::size_t node_bytes =
        pb.nodes.size() * sizeof(layout::BvhNode) + pb.nodes4.size() * sizeof(layout::Bvh4Node);
    r.nodes_buf = Buffer(ctx, budget, node_bytes, BufferKind::kStorage, "mesh block nodes");
    r.refs_buf = Buffer(ctx, budget, pb.refs.size() * 4, BufferKind::kStorage, "mesh block refs");
    r.triangles_buf = Buffer(ctx, budget, pb.triangles.size() * sizeof(layout::Triangle),
                             BufferKind::kStorage, "mesh block triangles");
    r.chunks_buf = Buffer(ctx, budget, pb.records.size() * sizeof(layout::MeshChunkRecord),
                          BufferKind::kStorage, "mesh block chunks");
    std::uint64_t v = 0;
    v = std::max(v, pb.nodes4.empty()
                        ? uploader_.Upload(r.nodes_buf, 0, std::span<const layout::BvhNode>(pb.nodes))
                        : uploader_.Upload(r.nodes_buf, 0, std::span<const layout::Bvh4Node>(pb.nodes4)));
    v = std::max(v, uploader_.Upload(r.refs_buf, 0, std::span<const std::uint32_t>(pb.refs)));
    v = std::max(v, uploader_.Upload(r.triangles_buf, 0, std::span<const layout::Triangle>(pb.triangles)));
    v = std::max(v, uploader_.Upload(r.chunks_buf, 0, std::span<const layout::MeshChunkRecord>(pb.records)));
    r.upload_value = v;
    r.nodes_view = BufferView(ctx, r.nodes_buf, VK_FORMAT_R32G32B32A32_UINT, 16);
    r.refs_view = BufferView(ctx, r.refs_buf, VK_FORMAT_R32_UINT, 4);
    r.triangles_view = BufferView(ctx, r.triangles_buf, VK_FORMAT_R32G32B32A32_SFLOAT, 16);
    r.chunks_view = BufferView(ctx, r.chunks_buf, VK_FORMAT_R32G32B32A32_UINT, 16);
  }
  r.uploaded = true;
  // The upload copied the data (into the buffer or the staging memory): the host level keeps
  // it or lets it go, and the loads that waited for room start.
  const std::vector<HostBlockCache::Started> started =
      host_cache_.Complete(r.host_key, std::move(r.prepared));
  r.prepared.reset();
  for (const HostBlockCache::Started& s : started) {
    Resident& d = Block(HostBlockOfKey(s.key));
    OOC_CHECK(d.deferred);
    d.deferred = false;
    if (s.hit)
      StartFromCache(d);
    else
      StartRead(d);
  }
}

void VulkanShadingBackend::Free(BlockId b) { blocks_.erase(graph_->BlockKey(b)); }

void VulkanShadingBackend::SetWindow(std::vector<ShadingPass> passes, const TravelGraph* graph,
                                     std::span<const BlockId> loads) {
  // The blocks stay: the next window's scheduler adopts them (SchedulerOptions::resident), and
  // block ids and sizes are the view's in every window. The states ended with their passes.
  io_.Drain();
  states_.clear();
  setup_.passes = std::move(passes);
  graph_ = graph;
  std::vector<std::uint32_t> keys;
  keys.reserve(loads.size());
  for (const BlockId& b : loads) keys.push_back(HostBlockKey(b, light_blocks_));
  host_cache_.SetFuture(std::move(keys));
}

BlockId VulkanShadingBackend::HostBlockOfKey(std::uint32_t key) const {
  return key < light_blocks_ ? LightBlockId(key) : MeshBlockId(key - light_blocks_);
}

void VulkanShadingBackend::AllocateState(std::uint32_t pass, std::uint64_t /*bytes*/) {
  const ShadingPass& p = setup_.passes[pass];
  const ShadingPass& sub = p;  // the pass's own samples
  const VkDeviceSize entries = VkDeviceSize(sub.sample_count) * p.cut_capacity;
  auto s = std::make_unique<State>();
  const VkDeviceSize bytes = setup_.cut_scratch ? CutBitsStateBytes(sub.sample_count, p.cut_capacity, 0)
                                                : entries * p.cut_entry_bytes;
  s->cuts = Buffer(*setup_.context, *setup_.budget, std::max<VkDeviceSize>(bytes, 4), BufferKind::kStorage,
                   setup_.cut_scratch ? "occlusion bits" : "lightcuts");
  // On a CPU device the state is fresh host memory that SAMPLELIGHTCUTS reads before it writes
  // (narrow entries: two to a word; the bits: word by word), so each page took a fault mapping
  // the zero page, then a copy-on-write fault with a TLB flush of the other kernel threads (the
  // target case: 6,550 pages of each, under KVM). Written here first, on the scheduler's thread
  // while the previous vertex's kernels run, each page takes one fault. The kernels read no entry
  // they have not written (with kTerminatedCuts none past a cut's terminator), so the contents
  // do not matter.
  if (s->cuts.host_visible() && setup_.context->properties().deviceType == VK_PHYSICAL_DEVICE_TYPE_CPU) {
    std::memset(s->cuts.mapped(), 0, s->cuts.size());
    s->cuts.FlushHostWrites(0, s->cuts.size());
  }
  states_[pass] = std::move(s);
}

void VulkanShadingBackend::FreeState(std::uint32_t pass) { states_.erase(pass); }

void VulkanShadingBackend::Visit(std::uint32_t vertex, bool first, bool last) {
  const TravelVertex& v = graph_->vertices[vertex];
  const ShadingPass& pass = setup_.passes[v.submatrix];
  const auto& rec = setup_.view->submatrices[pass.submatrix];
  const ShadingPass& sub = pass;  // the pass's own samples
  if (sub.sample_count == 0) return;
  Resident& light = Block(LightBlockId(graph_->submatrix_light_block[v.submatrix]));
  State& state = *states_.at(v.submatrix);
  Resident* mesh = v.mesh_block == kNoMeshBlock ? nullptr : &Block(MeshBlockId(v.mesh_block));

  layout::ShadingParams p{};
  p.sample_first = sub.sample_first;
  p.sample_count = sub.sample_count;
  p.max_cut = pass.cut_capacity;
  p.root = rec.light_root;
  p.exact_first = pass.exact_first;
  p.exact_count = pass.exact_count;
  p.flags = (setup_.exact ? layout::kShadingExact : 0u) |
            (pass.cut_entry_bytes == 2 ? layout::kShadingNarrowCut : 0u) |
            (setup_.cut_scratch ? layout::kShadingCutBits : 0u) | (first ? layout::kShadingFirstVisit : 0u) |
            (setup_.error_bound ? layout::kShadingErrorBound : 0u);
  p.error = setup_.error;
  p.min_distance2 = setup_.min_distance2;
  p.end_epsilon = 1e-4f;
  const BufferBinding unbound(dummy_);
  // Stored cuts: the state at binding 3. Recomputed: the scratch at 3, the state's bits at 9.
  const bool recompute = setup_.cut_scratch != nullptr;
  BufferBinding bindings[kShadingBindings] = {
      BufferBinding(*setup_.samples, samples_view_), BufferBinding(*setup_.materials, materials_view_),
      BufferBinding(light.words, light.words_view),
      recompute ? BufferBinding(*setup_.cut_scratch) : BufferBinding(state.cuts),
      BufferBinding(*setup_.accum), unbound, unbound, unbound, unbound,
      recompute ? BufferBinding(state.cuts) : unbound, BufferBinding(work_),
      // Without textures the kernels never read it; the dummy keeps the descriptor valid.
      BufferBinding(setup_.texture_color ? *setup_.texture_color : dummy_, texture_color_view_)};
  const VulkanContext& ctx = *setup_.context;
  std::vector<SemaphoreWait> waits;
  waits.push_back(uploader_.WaitFor(light.upload_value));
  if (mesh) waits.push_back(uploader_.WaitFor(mesh->upload_value));
  const bool cuts = first || recompute, visibility = mesh && mesh->chunk_count > 0;
  // One dispatch per kernel, or (a cancellable render) slices with a check between them; the
  // vertex's last kernel keeps its last slice for the submission below.
  auto run = [&](const ComputePipeline& pipeline, std::uint64_t threads, bool last_kernel) {
    const WorkgroupGrid g = MakeWorkgroupGrid(ctx, threads, layout::kShadingLocalSize);
    p.group_count = g.group_count;
    p.group_multiplier = g.multiplier;
    if (setup_.between_slices) {
      DispatchInSlices(ctx, batch_, pipeline, bindings, p, g, waits, setup_.between_slices, last_kernel);
    } else {
      batch_.Dispatch(pipeline, bindings, p, g);
      batch_.ComputeBarrier();
    }
  };
  const Kernels& k = KernelsFor(light.oriented_emitters);
  if (cuts) run(k.lightcuts(), sub.sample_count, !visibility && !last);
  if (visibility) {
    bindings[5] = BufferBinding(mesh->nodes_buf, mesh->nodes_view);
    bindings[6] = BufferBinding(mesh->refs_buf, mesh->refs_view);
    bindings[7] = BufferBinding(mesh->triangles_buf, mesh->triangles_view);
    bindings[8] = BufferBinding(mesh->chunks_buf, mesh->chunks_view);
    p.chunk_count = mesh->chunk_count;
    // A sample per invocation, or whole runs of kCoherentSamples samples per entry (the
    // kernel's two invocation orders).
    const std::uint64_t runs = (sub.sample_count + layout::kCoherentSamples - 1) / layout::kCoherentSamples;
    const std::uint64_t threads = visibility_per_sample_
                                      ? std::uint64_t(sub.sample_count)
                                      : runs * layout::kCoherentSamples * pass.cut_capacity;
    run(k.visibility(), threads, !last);
    for (int b = 5; b < 9; ++b) bindings[b] = unbound;
  }
  if (last) run(k.integrate(), sub.sample_count, true);
  // The scheduler prefetches the next blocks while the kernels run (FinishVisit waits).
  batch_.Submit(waits);
}

void VulkanShadingBackend::FinishVisit(std::uint32_t /*vertex*/) { batch_.Wait(); }

WorkCounts VulkanShadingBackend::ReadWorkCounts() {
  if (batch_.recording()) batch_.SubmitAndWait();  // the fill, where no vertex ran
  std::uint32_t words[2 * layout::kWorkCounterCount];
  ReadBuffer(*setup_.context, *setup_.budget, work_, 0, std::span<std::uint32_t>(words));
  auto sum = [&](std::uint32_t k) {
    return std::uint64_t(words[2 * k]) | (std::uint64_t(words[2 * k + 1]) << 32);
  };
  WorkCounts w;
  w.cut_refinements = sum(layout::kWorkCutRefinements);
  w.visibility_tests = sum(layout::kWorkVisibilityTests);
  w.chunk_traversals = sum(layout::kWorkChunkTraversals);
  w.bvh_nodes_visited = sum(layout::kWorkBvhNodes);
  w.triangles_tested = sum(layout::kWorkTriangles);
  w.capped_cuts = sum(layout::kWorkCappedCuts);
  std::memcpy(&w.max_capped_bound, &words[2 * layout::kWorkMaxCappedBound], 4);
  return w;
}

double VulkanShadingBackend::IoBusySeconds() const { return io_.stats().busy_seconds; }

}  // namespace ooc::shade
