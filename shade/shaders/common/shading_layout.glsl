// Push-constant and buffer layouts of the shading kernels (SAMPLELIGHTCUTS, the cut's
// VISIBILITYTEST, INTEGRATE, RESOLVE), shared by C++ and GLSL in the manner of
// ooc/format/layout.h: 32-bit scalars only, so std430 and C++ agree. C++ includes it as
// "shading_layout.glsl" (shade/shaders/common is on the include path of the targets that do).
#ifndef OOC_SHADE_SHADING_LAYOUT_GLSL
#define OOC_SHADE_SHADING_LAYOUT_GLSL

#ifdef __cplusplus
#include <cstddef>
#include <cstdint>
namespace ooc::layout {
using uint = std::uint32_t;
#define OOC_SH_CONST(type, name, value) inline constexpr type name = value;
#else
#define OOC_SH_CONST(type, name, value) const type name = value;
#endif

// The largest lightcut a sample keeps (the per-sample state is sized for max_cut <= this;
// ooc/format/footprint.h's kMaxCutSizeLimit, the most `ooc-prep build --max-cut` allows).
OOC_SH_CONST(uint, kMaxCutCapacity, 256u)
OOC_SH_CONST(uint, kShadingLocalSize, 64u)
// VISIBILITYTEST's invocation order: runs of kCoherentSamples neighbouring samples (the view
// stores them in sample-tree order, so they are close in space) at the same cut entry, entry
// after entry, so a SIMD group traces segments from nearby points toward the same light node
// (neighbouring samples' cuts mostly agree) instead of one point toward as many lights. It
// doubled lavapipe's ray rate (8-wide SIMD); 1 gives the sample-major order.
OOC_SH_CONST(uint, kCoherentSamples, 8u)
OOC_SH_CONST(uint, kNoLight, 0xFFFFFFFFu)
// A cut entry of the per-sample state is its child reference (kLightLeafBit for a leaf) with
// this bit set once VISIBILITYTEST found it occluded by some mesh block: one word per entry, no
// separate occlusion array. Light blocks hold fewer than 2^30 nodes (PrepareBlock checks), so
// the bit is free in every reference, and no reference with it set equals kNoLight.
OOC_SH_CONST(uint, kCutOccludedBit, 0x40000000u)

// Narrow cut entries (flag kShadingNarrowCut): where the light block has at most
// kNarrowCutMaxLeaves leaves (so every node and leaf index is below 2^14), a cut entry is 16
// bits, two per word (entry k of a sample in the low half of word k / 2 when k is even): the
// index, kNarrowLeaf for a leaf, kNarrowOccluded once occluded, kNarrowNone for no light. It
// halves the state. The pass's capacity is then even, so a sample's entries fill whole words:
// SAMPLELIGHTCUTS writes them from the sample's one invocation, and VISIBILITYTEST, whose
// invocations are per entry, marks occlusion with atomicOr. shading_common.glsl's CutWord /
// StoreCutEntry / MarkCutOccluded hide the format.
OOC_SH_CONST(uint, kNarrowCutMaxLeaves, 16384u)
OOC_SH_CONST(uint, kNarrowIndexMask, 0x3FFFu)
OOC_SH_CONST(uint, kNarrowOccluded, 0x4000u)
OOC_SH_CONST(uint, kNarrowLeaf, 0x8000u)
OOC_SH_CONST(uint, kNarrowNone, 0xFFFFu)

// Recomputed cuts (flag kShadingCutBits, `--cut-state recomputed`): the submatrix's state keeps
// only the occluded flags, one bit per cut entry (kCutBitWords(max_cut) words per sample), and
// SAMPLELIGHTCUTS runs again at every vertex of the submatrix into a scratch buffer shared by all
// submatrices (binding 3; the state is binding 9). A lightcut depends only on the sample, the
// light block and the push constants, so every visit rebuilds the same cut in the same order and
// the flags stay attached to the right entries. States shrink 6–16x for lightcut kernel time.
OOC_SH_CONST(uint, kCutBitsPerWord, 32u)

// Work counters (binding 10): 64-bit sums, each two words (low, high), that the kernels add
// to once per invocation, for the stats' `work` section.
OOC_SH_CONST(uint, kWorkCutRefinements, 0u)  // SAMPLELIGHTCUTS: nodes replaced by their children
OOC_SH_CONST(uint, kWorkVisibilityTests, 1u)  // VISIBILITYTEST: segments tested against a mesh block
OOC_SH_CONST(uint, kWorkChunkTraversals, 2u)  // ... and against a chunk whose box they cross
OOC_SH_CONST(uint, kWorkBvhNodes, 3u)         // BVH nodes visited
OOC_SH_CONST(uint, kWorkTriangles, 4u)        // triangles tested
OOC_SH_CONST(uint, kWorkCappedCuts, 5u)       // SAMPLELIGHTCUTS: cuts the capacity ended, not --error
// The largest error bound a capped cut was left with, relative to its estimate: the float's bits
// in the low word (atomicMax orders non-negative floats as their bits).
OOC_SH_CONST(uint, kWorkMaxCappedBound, 6u)
OOC_SH_CONST(uint, kWorkCounterCount, 7u)

// Flags of ShadingParams::flags.
OOC_SH_CONST(uint, kShadingExact, 1u)  // cut = leaves [exact_first, exact_first + exact_count)
OOC_SH_CONST(uint, kShadingNarrowCut, 2u)  // the cut entries are 16-bit (above)
OOC_SH_CONST(uint, kShadingCutBits, 4u)    // the state is occlusion bits, the cut is recomputed (above)
OOC_SH_CONST(uint, kShadingFirstVisit, 8u)  // the submatrix's first vertex: SAMPLELIGHTCUTS clears the bits
OOC_SH_CONST(uint, kShadingErrorBound, 16u)  // INTEGRATE sums each cut's error bound (SampleAccum)

// Push constants shared by the per-submatrix kernels (64 B).
struct ShadingParams {
  uint sample_first;     // the submatrix's samples in the view's sample array
  uint sample_count;
  uint max_cut;          // this pass's cut capacity per sample (<= kMaxCutCapacity): the state's stride
  uint root;             // child reference of the light subtree's root in the light block
  uint exact_first;      // kShadingExact: first leaf of this pass
  uint exact_count;      // kShadingExact: leaves in this pass (<= max_cut)
  uint flags;
  uint chunk_count;      // VISIBILITYTEST: chunks of the mesh block
  uint group_count;      // workgroup remapping (workgroup.glsl)
  uint group_multiplier;
  float error;           // --error: relative lightcut error threshold
  float min_distance2;   // geometry-term bound: d² is clamped from below to this
  float end_epsilon;     // relative shortening of shadow segments at the light end
  uint group_offset;     // the dispatch's first workgroup in the grid (a sliced VISIBILITYTEST)
  uint reserved1;
  uint reserved2;
};

// One geometry chunk of a resident mesh block (48 B): where its arrays start in the block's
// node / ref / triangle buffers, and its bounds for a quick segment test.
struct MeshChunkRecord {
  uint node_count;
  uint node_base;
  uint ref_base;
  uint triangle_base;
  float lo[3];
  uint reserved0;
  float hi[3];
  uint reserved1;
};

// Per-sample accumulators (48 B): radiance, its direct-light part, and what the stats report.
struct SampleAccum {
  float radiance[3];
  float clamped_luminance;  // luminance the geometry-term bound removed (unoccluded lights)
  float cut_size_sum;       // summed cut sizes over the sample's submatrices
  float cuts;               // submatrices that shaded the sample
  float shadow_rays;
  float direct[3];          // the part of radiance from bounce-0 cut entries (the direct AOV)
  float split_cuts;         // submatrices whose light block knew its VPLs' bounces (== cuts:
                            // direct is the whole split; else the archive predates format 1.2)
  float error_bound;        // kShadingErrorBound: bounds |luminance - its --exact value| (INTEGRATE)
};

// RESOLVE push constants.
struct ResolveParams {
  uint width;
  uint height;
  uint group_count;
  uint group_multiplier;
  uint flags;  // kResolve* bits
};
OOC_SH_CONST(uint, kResolveVisibleEmitters, 1u)  // add the radiance of emitters the camera sees

// CLAMPCOMPENSATION (kernels/clamp_compensation_kernel.glsl, render/clamp_compensation.h):
// per pixel of the frame, resident for the whole render where it may run, five arrays of vec4
// (each within maxStorageBufferRange up to 8 M pixels on lavapipe): the first sample's position
// and normal (w: 1 once a window held a sample of the pixel), the removed
// RGB twice, with the chromaticity of the samples' indirect radiance and of their whole
// radiance (every sample of the view must have split cuts for the first, which the windows
// only know together: the count leaves the one kCompensationUnsplit chooses in the first, w
// = 1 / share count), and what the pixel receives (w: the luminance of its removed light, for
// the stats); then a flag word for the view and one per 8 x 8 tile.
OOC_SH_CONST(uint, kCompensationPixelBytes, 80u)
OOC_SH_CONST(uint, kCompensationTile, 8u)  // the count's and the spread's workgroups: 8 x 8 pixels
// CLAMPCOMPENSATION push constants. kCompensationGather: width = the window's pixels (RESOLVE's
// grid), height 1. kCompensationCount and kCompensationSpread: the view's width and height.
struct CompensationParams {
  uint width;
  uint height;
  uint group_count;
  uint group_multiplier;
  uint pass;      // kCompensation*
  uint radius;    // kClampCompensationRadius
  float cap;      // kClampCompensationCap
  float cos_f32;  // kClampCompensationCos, the f32 variant's share test
  float distance2_f32;   // (kClampCompensationDistance x d_min)^2, the f32 variant's
  uint distance2_bits[2];  // ... as the host's double (low word first), the f64 variant's
  uint cos_bits[2];
  uint frame_width;  // the view's width (kCompensationGather's tile flags)
};
OOC_SH_CONST(uint, kCompensationGather, 0u)  // per window pixel: its samples' removed RGB, first sample
OOC_SH_CONST(uint, kCompensationCount, 1u)   // per pixel: its share count
OOC_SH_CONST(uint, kCompensationSpread, 2u)  // per pixel: what it receives from its neighbours
OOC_SH_CONST(uint, kCompensationUnsplit, 1u)  // flags[0]: some sample's cuts were not all split

#undef OOC_SH_CONST
#ifdef __cplusplus
static_assert(sizeof(ShadingParams) == 64);
static_assert(sizeof(MeshChunkRecord) == 48);
static_assert(sizeof(SampleAccum) == 48 && offsetof(SampleAccum, direct) == 28 && offsetof(SampleAccum, split_cuts) == 40);
static_assert(sizeof(ResolveParams) == 20);
static_assert(sizeof(CompensationParams) == 56);
}  // namespace ooc::layout
#endif

#endif  // OOC_SHADE_SHADING_LAYOUT_GLSL
