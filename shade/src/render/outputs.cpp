// A render's images: the EXR with the --aovs layers (direct, indirect, emission, cut_size,
// error_bound), the PNG.
#include "outputs.h"

#include <algorithm>
#include <string>
#include <vector>

#include "ooc/format/archive.h"
#include "ooc/format/log.h"
#include "ooc/shade/output/image_output.h"
#include "shard_image.h"

namespace ooc::shade::detail {
namespace {

// The --aovs layers as planes of `pixels` floats, plane (3 * layer + channel): direct (bounce-0
// VPLs), indirect (bounce >= 1) and emission (the emitters the camera sees, which resolve adds),
// so direct + indirect + emission = R, G, B.
std::vector<float> LightingLayers(const PreparedView& p, std::span<const layout::SampleAccum> acc,
                                  std::span<const float> compensation) {
  const ViewChunk& view = p.opened.view;
  const std::uint64_t pixels = std::uint64_t(view.width) * view.height;
  std::vector<float> layers(9 * pixels, 0.0f);
  for (std::size_t s = 0; s < acc.size(); ++s) {
    const layout::SurfaceSample& smp = view.samples[s];
    const layout::Material& m = p.opened.materials[smp.material & layout::kSampleMaterialMask];
    const bool front = (smp.material & layout::kSampleBackFace) == 0;
    const bool emits = p.adds_visible_emitters && (m.flags & layout::kMaterialEmissive) &&
                       (front || (m.flags & layout::kMaterialDoubleSided));
    for (int c = 0; c < 3; ++c) {
      layers[(0 + c) * pixels + smp.pixel] += smp.weight * acc[s].direct[c];
      layers[(3 + c) * pixels + smp.pixel] += smp.weight * (acc[s].radiance[c] - acc[s].direct[c]);
      if (emits) layers[(6 + c) * pixels + smp.pixel] += smp.weight * m.emission[c];
    }
  }
  // The clamp compensation's light (clamp_compensation.h) counts as indirect: at the corners and
  // contacts where the bound removes light, it is the bounce VPLs'.
  if (!compensation.empty())
    for (std::uint64_t q = 0; q < pixels; ++q)
      for (int c = 0; c < 3; ++c) layers[(3 + c) * pixels + q] += compensation[3 * q + c];
  return layers;
}

// A per-sample accumulator as a layer: each pixel's samples' values, weighted by their weights.
std::vector<float> SampleLayer(const ViewChunk& view, std::span<const layout::SampleAccum> acc,
                               float layout::SampleAccum::*field) {
  std::vector<float> layer(std::uint64_t(view.width) * view.height, 0.0f);
  for (std::size_t s = 0; s < acc.size(); ++s)
    layer[view.samples[s].pixel] += acc[s].*field * view.samples[s].weight;
  return layer;
}

// The record with each channel's checksum, and the record's own, as the EXR's attributes.
std::vector<ExrAttribute> ShardAttributes(nlohmann::json record, std::span<const float> rgb,
                                          std::span<const ExrChannel> extra) {
  const std::size_t pixels = rgb.size() / 3;
  nlohmann::json channels = nlohmann::json::object();
  std::vector<float> plane(pixels);
  for (int c = 0; c < 3; ++c) {
    for (std::size_t i = 0; i < pixels; ++i) plane[i] = rgb[3 * i + c];
    channels[std::string(1, "RGB"[c])] = ChannelChecksum(plane);
  }
  for (const ExrChannel& e : extra) channels[e.name] = ChannelChecksum(e.values);
  record["channels"] = std::move(channels);
  std::string text = record.dump();
  const std::string checksum = Hex64(Checksum64(std::as_bytes(std::span<const char>(text))));
  return {{kShardAttribute, std::move(text)}, {kShardChecksumAttribute, checksum}};
}

}  // namespace

void WriteImages(const RenderOptions& o, const PreparedView& p, const ResolvedView& resolved,
                 nlohmann::json shard_record) {
  const ViewChunk& view = p.opened.view;
  const std::uint64_t pixels = std::uint64_t(view.width) * view.height;
  const std::vector<layout::SampleAccum>& acc = resolved.accum;
  std::vector<ExrChannel> extra;
  std::vector<float> layers, cut_aov, bound_aov;
  if (o.aovs) {
    // The lighting layers need every light block's leaf_bounce (format 1.2): then split_cuts ==
    // cuts on every sample.
    const bool split = std::all_of(acc.begin(), acc.end(),
                                   [](const layout::SampleAccum& a) { return a.split_cuts == a.cuts; });
    if (split) {
      layers = LightingLayers(p, acc, resolved.compensation);
      const char* names[3] = {"direct", "indirect", "emission"};
      for (int l = 0; l < 3; ++l)
        for (int c = 0; c < 3; ++c)
          extra.push_back({std::string(names[l]) + "." + "RGB"[c],
                           std::span<const float>(layers).subspan((3 * l + c) * pixels, pixels)});
    } else {
      LogWarn(
          "--aovs: " + p.opened.archive.name() +
          " has light blocks without VPL bounce numbers (written before archive format 1.2): no direct, " +
          "indirect and emission layers, only cut_size and error_bound; re-run ooc-prep for them");
    }
    cut_aov = SampleLayer(view, acc, &layout::SampleAccum::cut_size_sum);
    extra.push_back({"cut_size", cut_aov});
    bound_aov = SampleLayer(view, acc, &layout::SampleAccum::error_bound);
    extra.push_back({"error_bound", bound_aov});
  }
  std::vector<ExrAttribute> attributes;
  if (!shard_record.is_null()) attributes = ShardAttributes(std::move(shard_record), resolved.rgb, extra);
  WriteExr(o.output.string(), int(view.width), int(view.height), resolved.rgb, extra, ExrPixelType::kFloat,
           attributes);
  if (!o.png.empty()) WritePng(o.png.string(), int(view.width), int(view.height), resolved.rgb);
}

}  // namespace ooc::shade::detail
