// shadow_ray_bench: the same shadow segments traced two ways, for bench/shade_speed_bench.py.
// Reads an archive written by ooc-prep and builds the segments its --exact render issues, from
// every surface sample of the view to the VPLs it receives light from (the sample sees the
// VPL's side and the VPL faces it), subsampled to --rays segments in sample order (the order
// the kernels trace them). Then traces them
//   - with the product's VISIBILITYTEST traversal (bvh_traverse.glsl with the chunk arrays as
//     texel buffers, as the shading kernel binds them) over the archive's geometry chunks,
//     timed by timestamp queries, one dispatch per chunk, in seven variants taking turns in
//     each repeat: the binary BVH as the archive has it (OccludedInChunk); its 4-wide collapse
//     (CollapseToBvh4, OccludedInChunk4) as the shading kernels run it, that nearest child
//     first, that with a triangle loop per leaf slot (OOC_BVH4_LEAVES 0, as before), that
//     pushing children without a branch per slot (OOC_BVH4_ORDER 2); and the 4-wide BVH
//     traversed by the whole subgroup one ray at a time and two at a time
//     (OccludedInChunk4Subgroup; only on devices with 8-lane subgroups);
//   - untimed, the per-lane (both leaf loops) and the cooperative BVH4 traversals with SIMD
//     utilization counters (the share of the subgroup's lanes active in each turn of the node
//     and leaf loops);
//   - with Embree 3 (rtcOccluded1M over the same triangles, RTC_BUILD_QUALITY_HIGH, one
//     block of rays per thread on --threads threads),
// and prints one JSON object: M rays/s of each, their ratio, and how many answers differ
// (kernel_* is the variant the shading kernels use, kBvhWidth).
// Segment ends are offset off their surfaces on the host (as the kernel's OffsetSegmentEnd
// does) and given to both tracers as plain segments, so both trace exactly the same rays.
//
//   shadow_ray_bench ARCHIVE [--rays N] [--threads T] [--repeat R]
#include <embree3/rtcore.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/chunks.h"
#include "ooc/format/error.h"
#include "ooc/format/layout.h"
#include "ooc/format/view_chunk.h"
#include "ooc/shade/shading/bvh4.h"
#include "ooc/shade/vulkan/compute_pipeline.h"
#include "ooc/shade/vulkan/device_memory.h"
#include "ooc/shade/vulkan/kernel_timer.h"
#include "ooc/shade/vulkan/vulkan_context.h"
#include "visibility_layout.glsl"

namespace ooc::shaders {
extern const std::span<const std::uint32_t> visibility_texel_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_near_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_slots_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_slots_counters_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_push_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_subgroup_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_subgroup2_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_counters_spirv;
extern const std::span<const std::uint32_t> visibility_bvh4_subgroup_counters_spirv;
}  // namespace ooc::shaders

namespace {

using namespace ooc;
using namespace ooc::shade;
using Clock = std::chrono::steady_clock;

struct V3 {
  float x, y, z;
};
V3 Sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
float Dot(V3 a, V3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }

// bvh_traverse.glsl's OffsetSegmentEnd: 2^-18 of the larger end's largest coordinate along the
// normal turned toward the other end; no offset for a zero normal.
V3 OffsetSegmentEnd(V3 p, V3 n, V3 toward) {
  const float len2 = Dot(n, n);
  if (!(len2 > 0)) return p;
  const float inv = 1.0f / std::sqrt(len2);
  n = {n.x * inv, n.y * inv, n.z * inv};
  if (Dot(n, Sub(toward, p)) < 0) n = {-n.x, -n.y, -n.z};
  const float a = std::max({std::abs(p.x), std::abs(toward.x), std::abs(p.y), std::abs(toward.y),
                            std::abs(p.z), std::abs(toward.z)});
  const float o = a / 262144.0f;
  return {p.x + n.x * o, p.y + n.y * o, p.z + n.z * o};
}

struct Vpl {
  V3 position, normal;  // normal zero: not on a surface (point light); kinds >= 2 skipped
};

struct Scene {
  std::vector<layout::SurfaceSample> samples;
  std::vector<Vpl> vpls;
  std::vector<GeometryChunk> chunks;
};

Scene Load(const std::string& path) {
  const ArchiveReader r = ArchiveReader::Open(path);
  Scene s;
  const auto views = r.FindAll(ChunkKind::kView);
  if (views.empty()) ThrowBadInput(path + ": no view");
  s.samples = DecodeViewChunk(r.ReadChunk(views[0]), r.Where(views[0])).samples;
  for (std::size_t e : r.FindAll(ChunkKind::kLightBlock)) {
    const LightTree t = DecodeLightTree(r.ReadChunk(e), r.Where(e));
    for (std::size_t i = 0; i < t.leaf_count(); ++i) {
      const float* p = &t.leaf_position[3 * i];
      const float* n = &t.leaf_normal[3 * i];
      if (std::abs(n[0]) >= 2.0f) continue;  // spot and directional codes: not a point
      s.vpls.push_back({{p[0], p[1], p[2]}, {n[0], n[1], n[2]}});
    }
  }
  for (std::size_t e : r.FindAll(ChunkKind::kGeometry))
    s.chunks.push_back(DecodeGeometryChunk(r.ReadChunk(e), r.Where(e)));
  return s;
}

// Segments of the exact render, every `stride`-th (sample, VPL) pair kept, in sample order.
std::vector<layout::ShadowSegment> Segments(const Scene& s, std::uint64_t rays) {
  std::uint64_t pairs = 0;
  const auto receives = [&](const layout::SurfaceSample& x, const Vpl& v) {
    const V3 p{x.position[0], x.position[1], x.position[2]}, n{x.normal[0], x.normal[1], x.normal[2]};
    const V3 d = Sub(v.position, p);
    if (!(Dot(d, d) > 0) || Dot(n, d) <= 0) return false;
    return Dot(v.normal, v.normal) < 0.25f || Dot(v.normal, d) < 0;  // point light, or facing x
  };
  const std::uint64_t all = std::uint64_t(s.samples.size()) * s.vpls.size();
  const std::uint64_t stride = std::max<std::uint64_t>(1, all / std::max<std::uint64_t>(rays * 2, 1));
  std::vector<layout::ShadowSegment> out;
  for (std::uint64_t k = 0; k < all && out.size() < rays; k += stride, ++pairs) {
    const layout::SurfaceSample& x = s.samples[k / s.vpls.size()];
    const Vpl& v = s.vpls[k % s.vpls.size()];
    if (!receives(x, v)) continue;
    const V3 p{x.position[0], x.position[1], x.position[2]}, n{x.normal[0], x.normal[1], x.normal[2]};
    const V3 a = OffsetSegmentEnd(p, n, v.position), b = OffsetSegmentEnd(v.position, v.normal, p);
    layout::ShadowSegment seg{};
    seg.origin[0] = a.x, seg.origin[1] = a.y, seg.origin[2] = a.z;
    seg.end[0] = b.x, seg.end[1] = b.y, seg.end[2] = b.z;
    out.push_back(seg);
  }
  return out;
}

struct Traced {
  std::vector<std::uint32_t> occluded;
  double seconds = 0;       // best of the repeats: device time (GPU), wall (Embree)
  double wall_seconds = 0;  // GPU: submit to readback
};

// The kernel variants, in the order they take turns.
struct Variant {
  const char* name;
  std::span<const std::uint32_t> spirv;
  bool wide;
};
const Variant kVariants[] = {{"bvh2", shaders::visibility_texel_spirv, false},
                             {"bvh4", shaders::visibility_bvh4_spirv, true},
                             {"bvh4_near", shaders::visibility_bvh4_near_spirv, true},
                             {"bvh4_slots", shaders::visibility_bvh4_slots_spirv, true},
                             {"bvh4_push", shaders::visibility_bvh4_push_spirv, true},
                             {"bvh4_subgroup", shaders::visibility_bvh4_subgroup_spirv, true},
                             {"bvh4_subgroup2", shaders::visibility_bvh4_subgroup2_spirv, true}};
constexpr int kVariantCount = 7;
// The subgroup-cooperative variants need 8-lane subgroups (lavapipe on AVX2); elsewhere skipped.
bool SubgroupVariant(int v) { return v >= 5; }

// The SIMD utilization runs (untimed, after the timed ones): the per-lane BVH4 traversal and the
// cooperative one with OOC_BVH_SIMD_COUNTERS, their counters summed over the dispatches.
const Variant kCounterVariants[] = {
    {"bvh4", shaders::visibility_bvh4_counters_spirv, true},
    {"bvh4_slots", shaders::visibility_bvh4_slots_counters_spirv, true},
    {"bvh4_subgroup", shaders::visibility_bvh4_subgroup_counters_spirv, true}};
struct SimdCounts {
  std::uint64_t subgroups = 0, lanes_with_segment = 0, node_turns = 0, node_lanes = 0, leaf_turns = 0,
                leaf_lanes = 0, nodes = 0, triangles = 0;
};

// The compute subgroup size when compute shaders have ballot and shuffle operations, else 0.
std::uint32_t SubgroupSize(VkPhysicalDevice device) {
  VkPhysicalDeviceSubgroupProperties sub{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
  VkPhysicalDeviceProperties2 p2{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
  p2.pNext = &sub;
  vkGetPhysicalDeviceProperties2(device, &p2);
  const VkSubgroupFeatureFlags need =
      VK_SUBGROUP_FEATURE_BASIC_BIT | VK_SUBGROUP_FEATURE_BALLOT_BIT | VK_SUBGROUP_FEATURE_SHUFFLE_BIT;
  if ((sub.supportedStages & VK_SHADER_STAGE_COMPUTE_BIT) == 0 || (sub.supportedOperations & need) != need)
    return 0;
  return sub.subgroupSize;
}

std::vector<Traced> TraceKernel(const Scene& s, const std::vector<layout::ShadowSegment>& segs, int repeat,
                                std::string& device, std::uint64_t nodes[2], std::vector<SimdCounts>& simd,
                                std::uint32_t& subgroup_size) {
  const VulkanContext ctx{VulkanContextOptions{}};
  device = ctx.device_info().name;
  subgroup_size = SubgroupSize(ctx.physical_device());
  const bool subgroups = subgroup_size == 8;
  DeviceBudget budget(ctx.device_info().device_local_bytes);
  const auto make_pipeline = [&](const Variant& v, std::uint32_t bindings) {
    ComputePipelineDesc desc;
    desc.name = v.name;
    desc.spirv = v.spirv;
    desc.storage_buffer_count = bindings;
    desc.push_constant_bytes = sizeof(layout::VisibilityParams);
    desc.texel_buffer_mask = 0b111u;
    return std::make_unique<ComputePipeline>(ctx, desc);
  };
  std::vector<std::unique_ptr<ComputePipeline>> pipelines, counter_pipelines;
  for (int v = 0; v < kVariantCount; ++v)
    pipelines.push_back(!SubgroupVariant(v) || subgroups ? make_pipeline(kVariants[v], 5) : nullptr);
  for (const Variant& v : kCounterVariants)
    counter_pipelines.push_back(subgroups ? make_pipeline(v, 6) : nullptr);
  struct Chunk {
    Buffer nodes[2], refs, triangles;  // nodes: binary, 4-wide
    BufferView nv[2], rv, tv;
    std::uint32_t node_count[2];
  };
  std::vector<Chunk> chunks;
  Uploader up(ctx, budget);
  std::vector<SemaphoreWait> waits;
  nodes[0] = nodes[1] = 0;
  for (const GeometryChunk& c : s.chunks) {
    Chunk d;
    const std::vector<layout::Bvh4Node> wide = CollapseToBvh4(c.nodes, "chunk");
    d.nodes[0] = Buffer(ctx, budget, c.nodes.size() * sizeof(layout::BvhNode), BufferKind::kStorage, "nodes");
    d.nodes[1] = Buffer(ctx, budget, wide.size() * sizeof(layout::Bvh4Node), BufferKind::kStorage, "nodes4");
    d.refs = Buffer(ctx, budget, c.refs.size() * 4, BufferKind::kStorage, "refs");
    d.triangles =
        Buffer(ctx, budget, c.triangles.size() * sizeof(layout::Triangle), BufferKind::kStorage, "triangles");
    waits.push_back(up.WaitFor(up.Upload(d.nodes[0], 0, std::span<const layout::BvhNode>(c.nodes))));
    waits.push_back(up.WaitFor(up.Upload(d.nodes[1], 0, std::span<const layout::Bvh4Node>(wide))));
    waits.push_back(up.WaitFor(up.Upload(d.refs, 0, std::span<const std::uint32_t>(c.refs))));
    waits.push_back(up.WaitFor(up.Upload(d.triangles, 0, std::span<const layout::Triangle>(c.triangles))));
    for (int w = 0; w < 2; ++w) d.nv[w] = BufferView(ctx, d.nodes[w], VK_FORMAT_R32G32B32A32_UINT, 16);
    d.rv = BufferView(ctx, d.refs, VK_FORMAT_R32_UINT, 4);
    d.tv = BufferView(ctx, d.triangles, VK_FORMAT_R32G32B32A32_SFLOAT, 16);
    d.node_count[0] = std::uint32_t(c.nodes.size());
    d.node_count[1] = std::uint32_t(wide.size());
    nodes[0] += c.nodes.size();
    nodes[1] += wide.size();
    chunks.push_back(std::move(d));
  }
  Buffer seg_buf(ctx, budget, segs.size() * sizeof(layout::ShadowSegment), BufferKind::kStorage, "segments");
  Buffer flags(ctx, budget, segs.size() * 4, BufferKind::kStorage, "occlusion");
  waits.push_back(up.WaitFor(up.Upload(seg_buf, 0, std::span<const layout::ShadowSegment>(segs))));
  {
    ComputeBatch sync(ctx);
    sync.SubmitAndWait(waits);
  }
  Buffer counters(ctx, budget, 8 * 4, BufferKind::kStorage, "simd counters");
  // Traces every segment with `pipeline` over every chunk (the flags cleared first), under `timer`.
  const auto record = [&](ComputeBatch& batch, const ComputePipeline& pipeline, int w, bool with_counters) {
    batch.Fill(flags, 0u);
    if (with_counters) batch.Fill(counters, 0u);
    const WorkgroupGrid grid = MakeWorkgroupGrid(ctx, segs.size(), layout::kVisibilityLocalSize);
    for (const Chunk& d : chunks) {
      layout::VisibilityParams p{
          std::uint32_t(segs.size()), d.node_count[w], 0, 0, 0, grid.group_count, grid.multiplier,
          layout::kShadowEndEpsilon};
      const BufferBinding b[] = {BufferBinding(d.nodes[w], d.nv[w]),
                                 BufferBinding(d.refs, d.rv),
                                 BufferBinding(d.triangles, d.tv),
                                 seg_buf,
                                 flags,
                                 counters};
      batch.Dispatch(pipeline, std::span<const BufferBinding>(b, with_counters ? 6 : 5), p, grid);
      batch.ComputeBarrier();
    }
  };
  std::vector<Traced> out(kVariantCount);
  for (Traced& t : out) t.seconds = t.wall_seconds = 1e30;
  for (int r = 0; r < repeat; ++r) {
    for (int v = 0; v < kVariantCount; ++v) {
      if (!pipelines[v]) continue;
      Traced& t = out[v];
      KernelTimer timer(ctx, std::uint32_t(chunks.size()) + 1);
      ComputeBatch batch(ctx);
      batch.SetTimer(&timer);
      record(batch, *pipelines[v], kVariants[v].wide ? 1 : 0, false);
      const auto start = Clock::now();
      batch.SubmitAndWait();
      t.wall_seconds = std::min(t.wall_seconds, std::chrono::duration<double>(Clock::now() - start).count());
      double device_s = 0;
      for (const auto& [name, k] : timer.totals()) device_s += k.seconds;
      t.seconds = std::min(t.seconds, device_s);
      if (r == repeat - 1) {
        t.occluded.resize(segs.size());
        ReadBuffer(ctx, budget, flags, 0, std::span<std::uint32_t>(t.occluded));
      }
    }
  }
  simd.assign(std::size(kCounterVariants), SimdCounts{});
  for (std::size_t v = 0; v < std::size(kCounterVariants); ++v) {
    if (!counter_pipelines[v]) continue;
    ComputeBatch batch(ctx);
    record(batch, *counter_pipelines[v], 1, true);
    batch.SubmitAndWait();
    std::uint32_t c[8];
    ReadBuffer(ctx, budget, counters, 0, std::span<std::uint32_t>(c));
    simd[v] = {c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]};
  }
  return out;
}

Traced TraceEmbree(const Scene& s, const std::vector<layout::ShadowSegment>& segs, int threads, int repeat) {
  const std::string config = "threads=" + std::to_string(threads);
  RTCDevice device = rtcNewDevice(config.c_str());
  RTCScene scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(scene, RTC_BUILD_QUALITY_HIGH);
  std::size_t count = 0;
  for (const GeometryChunk& c : s.chunks) count += c.triangles.size();
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 12, 3 * count));
  auto* idx = static_cast<unsigned*>(
      rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 12, count));
  std::size_t k = 0;
  for (const GeometryChunk& c : s.chunks)
    for (const layout::Triangle& t : c.triangles) {
      std::memcpy(v + 9 * k, t.v0, 12);
      std::memcpy(v + 9 * k + 3, t.v1, 12);
      std::memcpy(v + 9 * k + 6, t.v2, 12);
      idx[3 * k] = unsigned(3 * k), idx[3 * k + 1] = unsigned(3 * k + 1),
              idx[3 * k + 2] = unsigned(3 * k + 2);
      ++k;
    }
  rtcCommitGeometry(geom);
  rtcAttachGeometry(scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(scene);
  Traced t;
  t.seconds = 1e30;
  std::vector<RTCRay> rays(segs.size());
  for (int r = 0; r < repeat; ++r) {
    for (std::size_t i = 0; i < segs.size(); ++i) {
      const layout::ShadowSegment& g = segs[i];
      RTCRay& ray = rays[i];
      ray = {};
      ray.org_x = g.origin[0], ray.org_y = g.origin[1], ray.org_z = g.origin[2];
      ray.dir_x = g.end[0] - g.origin[0], ray.dir_y = g.end[1] - g.origin[1],
      ray.dir_z = g.end[2] - g.origin[2];
      ray.tnear = 0, ray.tfar = 1.0f - layout::kShadowEndEpsilon, ray.mask = ~0u;
    }
    const auto start = Clock::now();
    std::vector<std::thread> pool;
    const std::size_t per = (segs.size() + threads - 1) / threads;
    for (int w = 0; w < threads; ++w)
      pool.emplace_back([&, w] {
        RTCIntersectContext context;
        rtcInitIntersectContext(&context);
        context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
        const std::size_t first = w * per,
                          n = std::min(segs.size(), first + per) - std::min(segs.size(), first);
        constexpr std::size_t kBlock = 4096;  // rays per call
        for (std::size_t b = 0; b < n; b += kBlock)
          rtcOccluded1M(scene, &context, &rays[first + b], unsigned(std::min(kBlock, n - b)), sizeof(RTCRay));
      });
    for (auto& th : pool) th.join();
    t.seconds = std::min(t.seconds, std::chrono::duration<double>(Clock::now() - start).count());
  }
  t.occluded.resize(segs.size());
  for (std::size_t i = 0; i < segs.size(); ++i) t.occluded[i] = rays[i].tfar < 0 ? 1u : 0u;
  rtcReleaseScene(scene);
  rtcReleaseDevice(device);
  return t;
}

}  // namespace

int main(int argc, char** argv) {
  std::string archive;
  std::uint64_t rays = 4000000;
  int threads = int(std::max(1u, std::thread::hardware_concurrency())), repeat = 3;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      std::cout
          << "shadow_ray_bench ARCHIVE [--rays N] [--threads T] [--repeat R]\n"
             "Traces the shadow segments of ARCHIVE's exact render with the product's visibility kernel\n"
             "(over the binary BVH; its 4-wide collapse, that nearest child first, with a triangle loop\n"
             "per leaf slot, and pushing without a branch per slot; and the 4-wide BVH traversed by each\n"
             "8-lane subgroup, one ray and two rays at a time) and with Embree; prints M rays/s of each\n"
             "and the per-lane and cooperative traversals' SIMD utilization as JSON.\n";
      return 0;
    }
    if ((a == "--rays" || a == "--threads" || a == "--repeat") && i + 1 < argc) {
      const long long v = std::atoll(argv[++i]);
      if (v <= 0) {
        std::cerr << a << ": a positive number is required\n";
        return 1;
      }
      if (a == "--rays") rays = std::uint64_t(v);
      if (a == "--threads") threads = int(v);
      if (a == "--repeat") repeat = int(v);
    } else if (archive.empty() && a[0] != '-') {
      archive = a;
    } else {
      std::cerr << "shadow_ray_bench: unknown argument " << a << " (see --help)\n";
      return 1;
    }
  }
  if (archive.empty()) {
    std::cerr << "shadow_ray_bench: an ARCHIVE is required (see --help)\n";
    return 1;
  }
  try {
    const Scene scene = Load(archive);
    const std::vector<layout::ShadowSegment> segs = Segments(scene, rays);
    if (segs.empty()) ThrowBadInput(archive + ": no sample receives light from a VPL");
    std::string device;
    std::uint64_t nodes[2];
    std::vector<SimdCounts> simd;
    std::uint32_t subgroup_size = 0;
    const std::vector<Traced> kernels = TraceKernel(scene, segs, repeat, device, nodes, simd, subgroup_size);
    const Traced& gpu = kernels[layout::kBvhWidth == 4 ? 1 : 0];
    const Traced cpu = TraceEmbree(scene, segs, threads, repeat);
    std::uint64_t differ = 0, occluded = 0;
    for (std::size_t i = 0; i < segs.size(); ++i) {
      for (const Traced& k : kernels)
        if (!k.occluded.empty()) differ += (k.occluded[i] != 0) != (cpu.occluded[i] != 0);
      occluded += cpu.occluded[i] != 0;
    }
    std::size_t triangles = 0;
    for (const GeometryChunk& c : scene.chunks) triangles += c.triangles.size();
    const double n = double(segs.size());
    nlohmann::json j = {{"archive", archive},
                        {"device", device},
                        {"triangles", triangles},
                        {"chunks", scene.chunks.size()},
                        {"rays", segs.size()},
                        {"occluded_fraction", occluded / n},
                        {"kernel_bvh_width", layout::kBvhWidth},
                        {"bvh2_nodes", nodes[0]},
                        {"bvh4_nodes", nodes[1]},
                        {"kernel_mrays_per_s", n / gpu.seconds * 1e-6},
                        {"kernel_wall_mrays_per_s", n / gpu.wall_seconds * 1e-6},
                        {"embree_mrays_per_s", n / cpu.seconds * 1e-6},
                        {"embree_threads", threads},
                        {"ratio", (n / gpu.seconds) / (n / cpu.seconds)},
                        {"answers_differ", differ}};
    j["subgroup_size"] = subgroup_size;
    for (int v = 0; v < kVariantCount; ++v)
      if (!kernels[v].occluded.empty())
        j[std::string(kVariants[v].name) + "_mrays_per_s"] = n / kernels[v].seconds * 1e-6;
    // SIMD utilization: the share of the subgroup's lanes that have a segment, that are active in
    // a turn of the node loop, and in a turn of a leaf's triangle loop.
    for (std::size_t v = 0; v < simd.size(); ++v) {
      const SimdCounts& c = simd[v];
      if (c.subgroups == 0) continue;
      const double lanes = subgroup_size;
      j[std::string("simd_") + kCounterVariants[v].name] = {
          {"lanes_with_segment", c.lanes_with_segment / (lanes * c.subgroups)},
          {"node_loop_turns_per_subgroup", double(c.node_turns) / c.subgroups},
          {"node_loop_utilization", c.node_lanes / (lanes * std::max<std::uint64_t>(c.node_turns, 1))},
          {"leaf_loop_turns_per_subgroup", double(c.leaf_turns) / c.subgroups},
          {"leaf_loop_utilization", c.leaf_lanes / (lanes * std::max<std::uint64_t>(c.leaf_turns, 1))},
          {"nodes_per_ray", c.nodes / n},
          {"triangles_per_ray", c.triangles / n}};
    }
    std::cout << j.dump() << "\n";
    return 0;
  } catch (const Error& e) {
    std::cerr << "shadow_ray_bench: " << e.what() << "\n";
    return int(e.code());
  }
}
