// ooc-shade: the shading service. `render` renders one view of an archive; `serve` is the
// daemon of DESIGN §7. Thin main: parse flags, call ooc_shade, map errors to exit codes.
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include <CLI/CLI.hpp>

#include "ooc/format/error.h"
#include "ooc/format/units.h"
#include "ooc/format/version.h"
#include "ooc/shade/image_metrics.h"
#include "ooc/shade/image_output.h"
#include "ooc/shade/render.h"

namespace {

constexpr const char* kExitCodes =
    "Exit codes: 0 ok, 1 bad arguments, 2 bad or unreadable input, 3 unsupported feature,\n"
    "            4 output/write failure, 5 resource limit (budget too small, graph overflow).";

}  // namespace

int main(int argc, char** argv) {
  using namespace ooc;
  CLI::App app{"ooc-shade: render out-of-core many-lights archives with Vulkan compute"};
  app.footer(kExitCodes);
  app.set_version_flag("--version", std::string("ooc-shade ") + OOC_VERSION_STRING);
  app.require_subcommand(1);

  shade::RenderOptions o;
  std::string budget;
  auto* render = app.add_subcommand("render", "Render one view of ARCHIVE to an OpenEXR image");
  render->add_option("ARCHIVE", o.archive, "Archive written by ooc-prep build")->required();
  render->add_option("-o,--output", o.output, "OpenEXR image to write (float RGB)")->required();
  render->add_option("--view", o.view, "View name (default main)");
  render->add_option("--device-budget", budget, "Peak device memory, e.g. 256MiB (default: the device's)");
  render->add_option("--strategy", o.strategy, "Graph traversal: naive1 (default)")
      ->check(CLI::IsMember({"naive1", "naive2", "mst", "local", "ant", "auto"}));
  render->add_option("--error", o.error, "Lightcut relative error threshold (default 0.01)")
      ->check(CLI::Range(0.0f, 1.0f));
  render->add_flag("--exact", o.exact, "Sum every VPL at every sample (no lightcuts)");
  render->add_option("--stats", o.stats, "Write the stats record (JSON) here");
  render->add_option("--png", o.png, "Also write a tonemapped sRGB PNG preview");
  render->add_flag("--aovs", o.aovs, "Add direct, indirect and cut_size layers to the EXR");
  render->add_option("--device", o.device, "Vulkan device index or name substring (default: prefer discrete)");
  render->add_option("--effects", o.effects,
                     "Force effects on or off for experiments: glossy=on|off, occlusion=on|off, "
                     "visible_emitters=on|off (comma-separated; default: what prep's scene analysis decided)");

  std::string cmp_test, cmp_ref;
  bool cmp_json = false;
  auto* compare = app.add_subcommand("compare", "Error metrics of TEST.exr against REF.exr (scenes/README.md)");
  compare->add_option("TEST", cmp_test, "Image to measure")->required();
  compare->add_option("REF", cmp_ref, "Reference image")->required();
  compare->add_flag("--json", cmp_json, "Print JSON on stdout");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);
    return rc == 0 ? 0 : int(ExitCode::kBadArguments);
  }

  try {
    if (*render) {
      if (!budget.empty()) o.device_budget = ParseSize(budget, "--device-budget");
      shade::Render(o);
    } else if (*compare) {
      const shade::ExrImage t = shade::ReadExr(cmp_test), r = shade::ReadExr(cmp_ref);
      if (t.width != r.width || t.height != r.height)
        ThrowBadInput(cmp_test + ": " + std::to_string(t.width) + "x" + std::to_string(t.height) + " but " + cmp_ref +
                      " is " + std::to_string(r.width) + "x" + std::to_string(r.height));
      const nlohmann::json m = shade::ToJson(shade::CompareImages(t.rgb, r.rgb));
      if (cmp_json) std::cout << m.dump(2) << "\n";
      else
        for (const auto& [k, v] : m.items()) std::cout << k << " " << v << "\n";
    }
  } catch (const Error& e) {
    std::fprintf(stderr, "ooc-shade: error: %s\n", e.what());
    return int(e.code());
  } catch (const std::bad_alloc&) {
    std::fprintf(stderr, "ooc-shade: error: out of host memory\n");
    return int(ExitCode::kResourceLimit);
  }
  return 0;
}
