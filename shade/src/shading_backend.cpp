#include "ooc/shade/shading_backend.h"

#include <chrono>
#include <cstring>

#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/layout.h"

#include "../shaders/shading_layout.glsl"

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

// Slack per buffer for the driver's size alignment, so what a block really allocates never
// exceeds what the scheduler counted for it.
constexpr std::uint64_t kBufferSlack = 4096;
constexpr std::uint32_t kShadingBindings = 10;

ComputePipelineDesc Desc(const char* name, std::span<const std::uint32_t> spirv) {
  ComputePipelineDesc d;
  d.name = name;
  d.spirv = spirv;
  d.storage_buffer_count = kShadingBindings;
  d.push_constant_bytes = sizeof(layout::ShadingParams);
  return d;
}

}  // namespace

// A block in core: the host copy being read, then its device buffers.
struct VulkanShadingBackend::Resident {
  BlockId id;
  std::vector<std::vector<std::byte>> host;  // one payload per archive chunk
  std::vector<std::size_t> entries;
  std::vector<std::future<void>> reads;
  bool uploaded = false;
  std::uint64_t upload_value = 0;
  // Light block: its words, shared by every pass (scheduler submatrix) that uses the same
  // archive light block while one of them is resident. Mesh block: nodes, refs, triangles,
  // chunk records.
  std::shared_ptr<const Buffer> words;
  Buffer nodes, refs, triangles, chunks;
  std::uint32_t chunk_count = 0;
};

struct VulkanShadingBackend::State {
  Buffer cut_refs, occlusion;
};

std::uint64_t LightBlockDeviceBytes(const ArchiveReader& archive, std::size_t entry) {
  return archive.PayloadBytes(entry) + kBufferSlack;
}

std::uint64_t MeshBlockDeviceBytes(const ArchiveReader& archive, std::span<const std::size_t> geometry_entries) {
  // The block's node, ref and triangle arrays together are smaller than the chunks' payloads
  // (which hold them plus a header and padding); one record of 48 B per chunk; four buffers.
  std::uint64_t bytes = 4 * kBufferSlack;
  for (std::size_t e : geometry_entries) bytes += archive.PayloadBytes(e) + sizeof(layout::MeshChunkRecord);
  return bytes;
}

std::uint64_t PassStateBytes(std::uint32_t sample_count, std::uint32_t max_cut) {
  return 2 * (std::uint64_t(sample_count) * max_cut * 4 + kBufferSlack);
}

VulkanShadingBackend::VulkanShadingBackend(ShadingSetup setup)
    : setup_(std::move(setup)),
      uploader_(*setup_.context, *setup_.budget),
      lightcuts_(*setup_.context, Desc("lightcuts", setup_.glossy ? shaders::lightcuts_glossy_spirv : shaders::lightcuts_spirv)),
      visibility_(*setup_.context, Desc("cut_visibility", setup_.glossy ? shaders::cut_visibility_glossy_spirv
                                                                           : shaders::cut_visibility_spirv)),
      integrate_(*setup_.context, Desc("integrate", setup_.glossy ? shaders::integrate_glossy_spirv : shaders::integrate_spirv)),
      batch_(*setup_.context),
      dummy_(*setup_.context, *setup_.budget, 256, BufferKind::kStorage, "unbound binding") {
  file_ = io_.OpenFile(setup_.archive->name());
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

std::uint64_t VulkanShadingBackend::BeginLoad(BlockId b, std::uint64_t /*bytes*/) {
  OOC_CHECK(graph_ != nullptr);
  auto r = std::make_unique<Resident>();
  r->id = b;
  if (b.kind == BlockKind::kSubmatrix) {
    const auto& sub = setup_.view->submatrices[setup_.passes[b.index].submatrix];
    r->entries = {setup_.light_block_entry[sub.light_block]};
    // Another pass holds this archive light block on the device already: use its buffer
    // instead of reading and uploading a copy. The scheduler still counts the bytes for this
    // block too, so its accounting stays an upper bound of what is really allocated.
    const auto it = light_buffers_.find(sub.light_block);
    if (it != light_buffers_.end()) {
      if (auto shared = it->second.words.lock()) {
        r->words = std::move(shared);
        r->upload_value = it->second.upload_value;
        r->uploaded = true;
        r->entries.clear();
        ++light_blocks_shared_;
        const std::uint32_t key = graph_->BlockKey(b);
        blocks_[key] = std::move(r);
        return key;
      }
    }
  } else {
    r->entries = setup_.mesh_block_entries[b.index];
  }
  // ASYNCHRONOUSLYLOADBLOCK: the I/O thread reads the payloads while kernels run.
  r->host.resize(r->entries.size());
  for (std::size_t k = 0; k < r->entries.size(); ++k) {
    const std::size_t e = r->entries[k];
    r->host[k].resize(setup_.archive->PayloadBytes(e));
    r->reads.push_back(io_.Read(file_, setup_.archive->PayloadOffset(e), r->host[k].size(), r->host[k].data()));
  }
  const std::uint32_t key = graph_->BlockKey(b);
  blocks_[key] = std::move(r);
  return key;
}

void VulkanShadingBackend::WaitLoaded(BlockId b) {
  Resident& r = Block(b);
  if (r.uploaded) return;
  for (auto& f : r.reads) f.get();  // rethrows the read's ooc::Error
  r.reads.clear();
  const VulkanContext& ctx = *setup_.context;
  DeviceBudget& budget = *setup_.budget;
  for (std::size_t k = 0; k < r.entries.size(); ++k) {
    setup_.archive->VerifyPayload(r.entries[k], r.host[k]);
    bytes_read_ += r.host[k].size();
  }
  if (b.kind == BlockKind::kSubmatrix) {
    // The decoder validates every offset and child reference, so the kernels can trust it.
    (void)DecodeLightTree(r.host[0], setup_.archive->Where(r.entries[0]));
    auto words = std::make_shared<Buffer>(ctx, budget, r.host[0].size(), BufferKind::kStorage, "light block");
    r.upload_value = uploader_.Upload(*words, 0, std::span<const std::byte>(r.host[0]));
    r.words = words;
    const auto& sub = setup_.view->submatrices[setup_.passes[b.index].submatrix];
    light_buffers_[sub.light_block] = {words, r.upload_value};
  } else {
    std::vector<layout::BvhNode> nodes;
    std::vector<std::uint32_t> refs;
    std::vector<layout::Triangle> triangles;
    std::vector<layout::MeshChunkRecord> records;
    for (std::size_t k = 0; k < r.entries.size(); ++k) {
      const GeometryChunk c = DecodeGeometryChunk(r.host[k], setup_.archive->Where(r.entries[k]));
      layout::MeshChunkRecord rec{};
      rec.node_count = std::uint32_t(c.nodes.size());
      rec.node_base = std::uint32_t(nodes.size());
      rec.ref_base = std::uint32_t(refs.size());
      rec.triangle_base = std::uint32_t(triangles.size());
      for (int a = 0; a < 3; ++a) {
        rec.lo[a] = c.bounds.lo[a];
        rec.hi[a] = c.bounds.hi[a];
      }
      records.push_back(rec);
      nodes.insert(nodes.end(), c.nodes.begin(), c.nodes.end());
      refs.insert(refs.end(), c.refs.begin(), c.refs.end());
      triangles.insert(triangles.end(), c.triangles.begin(), c.triangles.end());
    }
    r.chunk_count = std::uint32_t(records.size());
    r.nodes = Buffer(ctx, budget, nodes.size() * sizeof(layout::BvhNode), BufferKind::kStorage, "mesh block nodes");
    r.refs = Buffer(ctx, budget, refs.size() * 4, BufferKind::kStorage, "mesh block refs");
    r.triangles = Buffer(ctx, budget, triangles.size() * sizeof(layout::Triangle), BufferKind::kStorage, "mesh block triangles");
    r.chunks = Buffer(ctx, budget, records.size() * sizeof(layout::MeshChunkRecord), BufferKind::kStorage, "mesh block chunks");
    std::uint64_t v = 0;
    v = std::max(v, uploader_.Upload(r.nodes, 0, std::span<const layout::BvhNode>(nodes)));
    v = std::max(v, uploader_.Upload(r.refs, 0, std::span<const std::uint32_t>(refs)));
    v = std::max(v, uploader_.Upload(r.triangles, 0, std::span<const layout::Triangle>(triangles)));
    v = std::max(v, uploader_.Upload(r.chunks, 0, std::span<const layout::MeshChunkRecord>(records)));
    r.upload_value = v;
  }
  r.host.clear();
  r.host.shrink_to_fit();
  r.uploaded = true;
}

void VulkanShadingBackend::Free(BlockId b) { blocks_.erase(graph_->BlockKey(b)); }

void VulkanShadingBackend::AllocateState(std::uint32_t pass, std::uint64_t /*bytes*/) {
  const auto& sub = setup_.view->submatrices[setup_.passes[pass].submatrix];
  const VkDeviceSize entries = VkDeviceSize(sub.sample_count) * setup_.max_cut;
  auto s = std::make_unique<State>();
  s->cut_refs = Buffer(*setup_.context, *setup_.budget, entries * 4, BufferKind::kStorage, "cut references");
  s->occlusion = Buffer(*setup_.context, *setup_.budget, entries * 4, BufferKind::kStorage, "occlusion flags");
  states_[pass] = std::move(s);
}

void VulkanShadingBackend::FreeState(std::uint32_t pass) { states_.erase(pass); }

void VulkanShadingBackend::Visit(std::uint32_t vertex, bool first, bool last) {
  const TravelVertex& v = graph_->vertices[vertex];
  const ShadingPass& pass = setup_.passes[v.submatrix];
  const auto& sub = setup_.view->submatrices[pass.submatrix];
  if (sub.sample_count == 0) return;
  Resident& light = Block(SubmatrixBlockId(v.submatrix));
  State& state = *states_.at(v.submatrix);
  Resident* mesh = v.mesh_block == kNoMeshBlock ? nullptr : &Block(MeshBlockId(v.mesh_block));

  layout::ShadingParams p{};
  p.sample_first = sub.sample_first;
  p.sample_count = sub.sample_count;
  p.max_cut = setup_.max_cut;
  p.root = sub.light_root;
  p.exact_first = pass.exact_first;
  p.exact_count = pass.exact_count;
  p.flags = setup_.exact ? layout::kShadingExact : 0u;
  p.error = setup_.error;
  p.min_distance2 = setup_.min_distance2;
  p.end_epsilon = 1e-4f;
  const BufferBinding unbound(dummy_);
  BufferBinding bindings[kShadingBindings] = {
      BufferBinding(*setup_.samples), BufferBinding(*setup_.materials), BufferBinding(*light.words),
      BufferBinding(state.cut_refs),  BufferBinding(state.occlusion),  BufferBinding(*setup_.accum),
      unbound, unbound, unbound, unbound};
  const VulkanContext& ctx = *setup_.context;
  if (first) {
    const WorkgroupGrid g = MakeWorkgroupGrid(ctx, sub.sample_count, layout::kShadingLocalSize);
    p.group_count = g.group_count;
    p.group_multiplier = g.multiplier;
    batch_.Dispatch(lightcuts_, bindings, p, g);
    batch_.ComputeBarrier();
  }
  if (mesh && mesh->chunk_count > 0) {
    bindings[6] = BufferBinding(mesh->nodes);
    bindings[7] = BufferBinding(mesh->refs);
    bindings[8] = BufferBinding(mesh->triangles);
    bindings[9] = BufferBinding(mesh->chunks);
    p.chunk_count = mesh->chunk_count;
    const WorkgroupGrid g = MakeWorkgroupGrid(ctx, std::uint64_t(sub.sample_count) * setup_.max_cut, layout::kShadingLocalSize);
    p.group_count = g.group_count;
    p.group_multiplier = g.multiplier;
    batch_.Dispatch(visibility_, bindings, p, g);
    batch_.ComputeBarrier();
    for (int k = 6; k < 10; ++k) bindings[k] = unbound;
  }
  if (last) {
    const WorkgroupGrid g = MakeWorkgroupGrid(ctx, sub.sample_count, layout::kShadingLocalSize);
    p.group_count = g.group_count;
    p.group_multiplier = g.multiplier;
    batch_.Dispatch(integrate_, bindings, p, g);
    batch_.ComputeBarrier();
  }
  std::vector<SemaphoreWait> waits;
  waits.push_back(uploader_.WaitFor(light.upload_value));
  if (mesh) waits.push_back(uploader_.WaitFor(mesh->upload_value));
  batch_.SubmitAndWait(waits);
}

double VulkanShadingBackend::IoBusySeconds() const { return io_.stats().busy_seconds; }

}  // namespace ooc::shade
