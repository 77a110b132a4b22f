// CLAMPCOMPENSATION: the energy the geometry-term bound removed, given back on the device
// (shade/src/render/clamp_compensation.h). Three passes over the per-pixel arrays
// (shading_layout.glsl):
//   kCompensationGather, per pixel of each sample window after its shading: the window's samples
//     of the pixel (RESOLVE's index, ascending) add their removed RGB, capped and coloured as the
//     header says, and the first window that holds the pixel sets its first sample;
//   kCompensationCount, per pixel with removed light: the pixels within `radius` whose first
//     sample shares it (Shares), itself included, kept as 1 / count beside the chosen colour;
//   kCompensationSpread, per pixel q: the sum over the pixels p within `radius` that have removed
//     light and share it with q of removed(p) / share_count(p), in the order the host's scatter
//     added them (rows, then columns of p). A gather, not a scatter: no float atomics, and the
//     same sum on every run. It relies on the share test being symmetric: dist2 of q - p is that
//     of p - q (negation is exact), and the cosine's products commute, summed in the same order.
// With OOC_COMPENSATION_FLOAT64 (the shaderFloat64 feature) the share test is the host's in
// double, bit for bit; else in float, where a pair within an ulp of the thresholds may decide
// the other way.
#extension GL_GOOGLE_include_directive : require

#include "ooc/format/layout.h"
#include "shading_layout.glsl"
#include "workgroup.glsl"

// The window's resident buffers as uniform texel buffers (lavapipe serves texelFetch several
// times faster than storage-buffer loads, bvh_traverse.glsl): SurfaceSample and SampleAccum as
// three RGBA32F texels each, the pixel index as R32_UINT.
layout(set = 0, binding = 0) uniform samplerBuffer sample_texels;
layout(set = 0, binding = 1) uniform samplerBuffer accum_texels;
layout(set = 0, binding = 2) uniform usamplerBuffer pixel_offset_texels;
layout(set = 0, binding = 3) uniform usamplerBuffer pixel_sample_texels;
layout(std430, set = 0, binding = 4) buffer Positions { vec4 positions[]; };  // w unused
layout(std430, set = 0, binding = 5) buffer Normals { vec4 normals[]; };      // w: has a first sample
layout(std430, set = 0, binding = 6) buffer RemovedSplit { vec4 removed_split[]; };
layout(std430, set = 0, binding = 7) buffer RemovedWhole { vec4 removed_whole[]; };
// Per pixel: the RGB it receives and the luminance of its removed light (the stats' sum).
layout(std430, set = 0, binding = 8) writeonly buffer Received { vec4 received[]; };
// [0]: kCompensationUnsplit; [1 + tile]: 1 where a pixel of that kTile x kTile tile (row-major
// over the frame's tiles) has removed light (either colour); then a bit per pixel, set by the
// count where it has removed light (LitBitsBase).
layout(std430, set = 0, binding = 9) coherent buffer Flags { uint flags[]; };
// The count's and the spread's reads of the neighbours: the same arrays as uniform texel
// buffers (RGBA32F, the bits as stored), which lavapipe serves several times faster than
// storage-buffer loads (bvh_traverse.glsl).
layout(set = 0, binding = 10) uniform samplerBuffer position_texels;
layout(set = 0, binding = 11) uniform samplerBuffer normal_texels;
layout(set = 0, binding = 12) uniform samplerBuffer removed_texels;  // removed_split after the count

layout(push_constant) uniform Push { CompensationParams params; };

layout(local_size_x = kShadingLocalSize) in;

float Luminance(vec3 c) { return 0.2126 * c.r + 0.7152 * c.g + 0.0722 * c.b; }

bool HasRemoved(vec3 r) { return r.x > 0.0 || r.y > 0.0 || r.z > 0.0; }

const uint kTile = kCompensationTile;  // the count's and the spread's tiles (below)

void Gather(uint k) {
  const uint begin = texelFetch(pixel_offset_texels, int(k)).x;
  const uint end = texelFetch(pixel_offset_texels, int(k + 1u)).x;
  if (begin == end) return;
  const int first = 3 * int(texelFetch(pixel_sample_texels, int(begin)).x);
  const vec4 normal_pixel = texelFetch(sample_texels, first + 1);  // normal, pixel
  const uint pixel = floatBitsToUint(normal_pixel.w);
  if (normals[pixel].w == 0.0) {
    positions[pixel] = vec4(texelFetch(sample_texels, first).xyz, 0.0);
    normals[pixel] = vec4(normal_pixel.xyz, 1.0);
  }
  vec3 split = removed_split[pixel].xyz, whole = removed_whole[pixel].xyz;
  bool unsplit = false;
  for (uint i = begin; i < end; ++i) {
    const int s = 3 * int(texelFetch(pixel_sample_texels, int(i)).x);
    // SampleAccum: radiance, clamped_luminance | cut_size_sum, cuts, shadow_rays, direct[0] |
    // direct[1], direct[2], split_cuts, error_bound
    const vec4 a0 = texelFetch(accum_texels, s), a1 = texelFetch(accum_texels, s + 1),
               a2 = texelFetch(accum_texels, s + 2);
    if (a2.z != a1.y) unsplit = true;  // split_cuts != cuts
    const float clamped = a0.w;
    if (!(clamped > 0.0)) continue;
    const vec3 radiance = a0.xyz;
    const float kept = Luminance(radiance);
    const float lum = min(clamped, params.cap * max(kept, 0.0));
    if (!(lum > 0.0)) continue;
    const float weight = texelFetch(sample_texels, s + 2).w;
    // Without split cuts the colour is the whole radiance's (negative parts dropped); with them
    // the indirect part's, or the whole's where that is not a colour.
    const vec3 w = max(radiance, vec3(0.0));
    const float wl = Luminance(w);
    vec3 c = radiance - vec3(a1.w, a2.x, a2.y);
    float cl = Luminance(c);
    if (!(cl > 0.0) || any(lessThan(c, vec3(0.0)))) {
      c = w;
      cl = wl;
    }
    if (cl > 0.0) split += weight * lum * c / cl;
    if (wl > 0.0) whole += weight * lum * w / wl;
  }
  removed_split[pixel] = vec4(split, 0.0);
  removed_whole[pixel] = vec4(whole, 0.0);
  if (unsplit) atomicOr(flags[0], kCompensationUnsplit);
  // Its tile has removed light (in either colour): the spread skips tiles with none near.
  if (HasRemoved(split) || HasRemoved(whole)) {
    const uint tiles_x = (params.frame_width + kTile - 1u) / kTile;
    const uint x = pixel % params.frame_width, y = pixel / params.frame_width;
    atomicOr(flags[1u + y / kTile * tiles_x + x / kTile], 1u);
  }
}

vec3 Removed(uint p, bool unsplit) { return unsplit ? removed_whole[p].xyz : removed_split[p].xyz; }


// Whether the removed light of the pixel whose first sample is (pp, np) is shared with the
// pixel of (pq, nq) (the host's rule, q == p aside; d = q - p as there).
bool Shares(vec3 pp, vec3 np, vec3 pq, vec3 nq) {
#ifdef OOC_COMPENSATION_FLOAT64
  precise double dist2 = 0.0LF, cosine = 0.0LF;
  for (int k = 0; k < 3; ++k) {
    precise double d = double(pq[k]) - double(pp[k]);
    dist2 += d * d;
    cosine += double(nq[k]) * double(np[k]);
  }
  return dist2 <= packDouble2x32(uvec2(params.distance2_bits[0], params.distance2_bits[1])) &&
         cosine >= packDouble2x32(uvec2(params.cos_bits[0], params.cos_bits[1]));
#else
  precise float dist2 = 0.0, cosine = 0.0;
  for (int k = 0; k < 3; ++k) {
    precise float d = pq[k] - pp[k];
    dist2 += d * d;
    cosine += nq[k] * np[k];
  }
  return dist2 <= params.distance2_f32 && cosine >= params.cos_f32;
#endif
}

// The count and the spread run a workgroup per kTile x kTile tile of pixels, an invocation per
// pixel (a tile far from removed light is skipped at once: NearRemoved), each over its own
// window of (2 radius + 1)^2 pixels clipped to the image, rows then columns: the host's order.
struct Tile {
  uint x, y;            // the invocation's pixel
  bool inside;          // within the image
  uint x0, x1, y0, y1;  // its window, clipped to the image
};

Tile TileOf(uint group) {
  const uint w = params.width, h = params.height, r = params.radius;
  const uint tiles_x = (w + kTile - 1u) / kTile;
  Tile t;
  t.x = group % tiles_x * kTile + gl_LocalInvocationID.x % kTile;
  t.y = group / tiles_x * kTile + gl_LocalInvocationID.x / kTile;
  t.inside = t.x < w && t.y < h;
  t.x0 = t.x >= r ? t.x - r : 0u;
  t.y0 = t.y >= r ? t.y - r : 0u;
  t.x1 = min(w - 1u, t.x + r);
  t.y1 = min(h - 1u, t.y + r);
  return t;
}

// The count's bits: pixel (x, y) has removed light (after the tile flags, a row of words per
// image row).
uint LitWordsPerRow() { return (params.width + 31u) / 32u; }
uint LitBitsBase() {
  return 1u + ((params.width + kTile - 1u) / kTile) * ((params.height + kTile - 1u) / kTile);
}

// Also leaves the chosen colour in removed_split with w = 1 / share count (0 without removed
// light): the one array the spread reads per neighbour.
void Count(Tile t, bool unsplit) {
  if (!t.inside) return;
  const uint p = t.y * params.width + t.x;
  const vec3 removed = Removed(p, unsplit);
  if (!HasRemoved(removed)) {
    removed_split[p] = vec4(removed, 0.0);
    return;
  }
  const vec3 pp = positions[p].xyz, np = normals[p].xyz;
  uint n = 0u;
  for (uint qy = t.y0; qy <= t.y1; ++qy)
    for (uint qx = t.x0; qx <= t.x1; ++qx) {
      const uint q = qy * params.width + qx;
      const vec4 nq = texelFetch(normal_texels, int(q));
      if (nq.w == 0.0) continue;  // no sample
      if (q == p || Shares(pp, np, texelFetch(position_texels, int(q)).xyz, nq.xyz)) ++n;
    }
  removed_split[p] = vec4(removed, 1.0 / float(n));
  atomicOr(flags[LitBitsBase() + t.y * LitWordsPerRow() + t.x / 32u], 1u << (t.x % 32u));
}

// Whether a tile within one tile of `group`'s has removed light (Gather's flags).
bool NearRemoved(uint group) {
  const uint tiles_x = (params.width + kTile - 1u) / kTile, tiles_y = (params.height + kTile - 1u) / kTile;
  const uint tx = group % tiles_x, ty = group / tiles_x;
  for (uint y = ty > 0u ? ty - 1u : 0u; y <= min(tiles_y - 1u, ty + 1u); ++y)
    for (uint x = tx > 0u ? tx - 1u : 0u; x <= min(tiles_x - 1u, tx + 1u); ++x)
      if (flags[1u + y * tiles_x + x] != 0u) return true;
  return false;
}

void Spread(Tile t, uint group) {
  if (!t.inside) return;
  const uint q = t.y * params.width + t.x;
  if (!NearRemoved(group)) {
    received[q] = vec4(0.0);
    return;
  }
  const vec3 pq = positions[q].xyz, nq = normals[q].xyz;
  vec3 sum = vec3(0.0);
  if (normals[q].w != 0.0) {  // a pixel with samples
    // Row by row, only the window's pixels with removed light (the count's bits), left to
    // right: a lane's loop ends with its neighbours, not after every one of the window's.
    const uint words = LitWordsPerRow(), first = t.x0 / 32u, shift = t.x0 % 32u;
    const uint span = t.x1 - t.x0 + 1u;  // at most 2 radius + 1 <= 17 bits: one or two words
    for (uint py = t.y0; py <= t.y1; ++py) {
      const uint base = LitBitsBase() + py * words;
      uint bits = flags[base + first] >> shift;
      if (shift + span > 32u) bits |= flags[base + first + 1u] << (32u - shift);
      bits &= (1u << span) - 1u;
      while (bits != 0u) {
        const uint px = t.x0 + uint(findLSB(bits));
        bits &= bits - 1u;
        const uint p = py * params.width + px;
        const vec4 removed = texelFetch(removed_texels, int(p));  // w: 1 / share count
        if (p == q ||
            Shares(texelFetch(position_texels, int(p)).xyz, texelFetch(normal_texels, int(p)).xyz, pq, nq))
          sum += removed.xyz * removed.w;
      }
    }
  }
  const vec4 own = removed_split[q];
  received[q] = vec4(sum, own.w != 0.0 ? Luminance(own.xyz) : 0.0);
}

void main() {
  const uint group = RemappedWorkgroup(params.group_count, params.group_multiplier);
  if (params.pass == kCompensationGather) {
    const uint i = group * kShadingLocalSize + gl_LocalInvocationID.x;
    if (i < params.width * params.height) Gather(i);
    return;
  }
  if (group >= params.group_count) return;
  const bool unsplit = (flags[0] & kCompensationUnsplit) != 0u;
  const Tile t = TileOf(group);
  if (params.pass == kCompensationCount)
    Count(t, unsplit);
  else
    Spread(t, group);
}
