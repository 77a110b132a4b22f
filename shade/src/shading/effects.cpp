// ResolveEffects: the effects a render simulates, from the manifest, the materials and --effects.
#include "ooc/shade/shading/effects.h"

#include <sstream>

#include "ooc/format/error.h"
#include "ooc/format/log.h"

namespace ooc::shade {

Effects ResolveEffects(const nlohmann::json& manifest_effects, std::span<const layout::Material> materials,
                       const std::string& overrides, bool view_has_texture_colors) {
  Effects e;
  if (manifest_effects.is_object()) {
    e.report = manifest_effects;
  } else {
    // An archive written before the scene analysis existed: decide from what shade can see.
    bool glossy = false;
    for (const auto& m : materials) glossy |= (m.flags & layout::kMaterialGlossy) != 0;
    e.report = {{"direct", {{"simulated", true}, {"why", "the archive's VPLs"}}},
                {"indirect", {{"simulated", true}, {"why", "the archive's VPLs (no scene analysis stored)"}}},
                {"glossy",
                 {{"simulated", glossy},
                  {"why", glossy ? "a material has a specular lobe" : "every material is diffuse"}}},
                {"visible_emitters", {{"simulated", true}, {"why", "no scene analysis stored"}}},
                {"textures", {{"simulated", false}, {"why", "the archive predates textures"}}},
                {"occlusion", {{"simulated", true}, {"why", "no scene analysis stored"}}}};
  }
  auto simulated = [&](const char* name) {
    return e.report.contains(name) && e.report[name].is_object() && e.report[name].value("simulated", false);
  };
  e.glossy = simulated("glossy");
  e.occlusion = simulated("occlusion");
  e.visible_emitters = simulated("visible_emitters");
  // The view's own samples decide: the manifest's analysis was made for the build's view.
  e.textures = view_has_texture_colors;
  if (e.textures != simulated("textures"))
    e.report["textures"] = {{"simulated", e.textures},
                            {"why", e.textures ? "the view's samples carry texture colours"
                                               : "the view's samples see no textured material"}};

  std::stringstream list(overrides);
  std::string item;
  while (std::getline(list, item, ',')) {
    if (item.empty()) continue;
    const auto eq = item.find('=');
    const std::string name = item.substr(0, eq), value = eq == std::string::npos ? "" : item.substr(eq + 1);
    if (value != "on" && value != "off")
      ThrowBadArguments("--effects: '" + item + "' is not NAME=on or NAME=off");
    const bool on = value == "on";
    bool* target = name == "glossy"             ? &e.glossy
                   : name == "occlusion"        ? &e.occlusion
                   : name == "visible_emitters" ? &e.visible_emitters
                   : name == "textures"         ? &e.textures
                                                : nullptr;
    if (name == "textures" && on && !view_has_texture_colors)
      ThrowBadArguments(
          "--effects textures=on: the view stores no texture colours (no sample sees a "
          "textured material, or the archive predates textures); re-run ooc-prep");
    if (!target) {
      if (name == "direct" || name == "indirect")
        ThrowBadArguments("--effects: " + name +
                          " is decided when the archive is built (ooc-prep build --bounces, "
                          "the scene's lights and materials); re-run ooc-prep");
      ThrowBadArguments("--effects: unknown effect '" + name +
                        "' (glossy, occlusion, visible_emitters, textures)");
    }
    if (!on && simulated(name.c_str()))
      LogWarn("--effects " + item + ": the scene needs " + name + " (" +
              e.report[name].value("why", std::string()) + "); forcing it off changes the image");
    *target = on;
    e.report[name]["simulated"] = on;
    e.report[name]["why"] =
        "forced " + value + " by --effects (scene analysis: " +
        (e.report[name].contains("why") ? e.report[name]["why"].get<std::string>() : std::string("none")) +
        ")";
  }
  return e;
}

}  // namespace ooc::shade
