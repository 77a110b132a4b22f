// The clamp compensation's spread on the host (the loop the render ran before
// CLAMPCOMPENSATION, kept as CompensateClampingOnHost) against the kernel, side by side in one
// process on the same synthetic corner frames (shade/tests/clamp_compensation_frame.h), at each
// --sizes N (N x N pixels, one sample each). Kernel: the gather of every window's samples, the
// count, the spread and the read-back, as the render runs them after the frame's samples are
// on the device (their upload is not timed; windows of at most 2 M samples, as the resident
// buffers' 128 MiB binding limit on lavapipe allows). Prints per size the wall and CPU
// (user + sys) seconds of each (the least of --repeat runs), their ratio, and the images' max
// abs difference and relMSE.
//   build/clamp_compensation_bench --sizes 256,512,2048 [--near 0.25] [--repeat 3]
#include <sys/resource.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include "clamp_compensation_frame.h"

namespace {

double CpuSeconds() {
  rusage u{};
  getrusage(RUSAGE_SELF, &u);
  return double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
         1e-6 * double(u.ru_utime.tv_usec + u.ru_stime.tv_usec);
}

double WallSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::uint32_t> sizes = {256, 512, 2048};
  double near = 0.25;
  int repeat = 3;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i];
    if (a == "--sizes") {
      sizes.clear();
      for (const char* p = argv[i + 1]; *p;) {
        char* end = nullptr;
        sizes.push_back(std::uint32_t(std::strtoul(p, &end, 10)));
        p = *end ? end + 1 : end;
      }
    } else if (a == "--repeat") {
      repeat = std::max(1, std::atoi(argv[i + 1]));
    } else if (a == "--near") {
      near = std::atof(argv[i + 1]);
    } else {
      std::fprintf(stderr, "usage: %s [--sizes 256,512,2048] [--near FRACTION] [--repeat N]\n", argv[0]);
      return 1;
    }
  }
  ooc::shade::VulkanContext context;
  ooc::shade::DeviceBudget budget;
  std::printf("device: %s, share test in %s\n", context.device_info().name.c_str(),
              context.shader_float64() ? "f64" : "f32");
  std::printf("%6s %9s %9s %9s %9s %9s %9s %9s %9s %10s %10s\n", "size", "samples", "lit_px", "host_s",
              "host_cpu", "kern_s", "kern_cpu", "wall_x", "cpu_x", "max_abs", "relMSE");
  for (std::uint32_t n : sizes) {
    const ooc::testing::CompensationFrame f = ooc::testing::MakeCompensationFrame(n, n, 7, true, near, 1);
    std::size_t lit = 0;
    {
      std::vector<bool> has(std::size_t(n) * n, false);
      for (std::size_t s = 0; s < f.accum.size(); ++s)
        if (f.accum[s].clamped_luminance > 0) has[f.view.samples[s].pixel] = true;
      for (bool b : has) lit += b;
    }
    // Each --repeat times, alternating; the least of each. The kernel's setup (in a render: while
    // the view is prepared) is not in its time: reported beside it, from the first run.
    double host_cpu = 1e30, host_wall = 1e30, kernel_cpu = 1e30, kernel_wall = 1e30, first_wall = 0;
    double setup_wall = 0;  // the first ClampCompensationKernel: the pipeline's compile, the arrays' clear
    double gather_wall = 0, gather_device = 0, spread_device = 0;
    ooc::shade::detail::ClampCompensationResult host, device;
    const std::uint32_t windows = std::uint32_t((f.view.samples.size() + (2u << 20) - 1) / (2u << 20));
    for (int rep = 0; rep < repeat; ++rep) {
      double c0 = CpuSeconds(), w0 = WallSeconds();
      host = ooc::shade::detail::CompensateClampingOnHost(f.view, f.accum, f.min_distance);
      host_cpu = std::min(host_cpu, CpuSeconds() - c0);
      host_wall = std::min(host_wall, WallSeconds() - w0);
      // RunCompensationKernel with the uploads outside the timing: the same steps, timed around
      // the gathers and the spread only.
      double cpu = 0, wall = 0;
      const ooc::ViewChunk& view = f.view;
      const std::uint64_t count_all = view.samples.size(), per = (count_all + windows - 1) / windows;
      const ooc::layout::Material material{};
      ooc::shade::detail::ResidentBuffers r = ooc::shade::detail::AllocateResidentBuffers(
          context, budget, per, std::uint64_t(n) * n, std::span<const ooc::layout::Material>(&material, 1),
          false, 0, false);
      const double setup0 = WallSeconds();
      ooc::shade::detail::ClampCompensationKernel kernel(context, budget, n, n);
      if (rep == 0) setup_wall = WallSeconds() - setup0;
      for (std::uint64_t first = 0; first < count_all; first += per) {
        const std::uint32_t count = std::uint32_t(std::min(per, count_all - first));
        std::vector<std::uint32_t> pixels;
        if (windows > 1) {
          for (std::uint64_t s = first; s < first + count; ++s) pixels.push_back(view.samples[s].pixel);
          std::sort(pixels.begin(), pixels.end());
          pixels.erase(std::unique(pixels.begin(), pixels.end()), pixels.end());
        }
        ooc::shade::detail::LoadWindow(context, r, view, std::uint32_t(first), count, pixels);
        r.uploader->Upload(r.accum, 0,
                           std::span<const ooc::layout::SampleAccum>(f.accum.data() + first, count));
        r.uploader->WaitIdle();
        c0 = CpuSeconds();
        w0 = WallSeconds();
        kernel.GatherWindow(r, windows > 1 ? pixels.size() : std::uint64_t(n) * n);
        cpu += CpuSeconds() - c0;
        wall += WallSeconds() - w0;
      }
      const double g_wall = wall, g_device = kernel.kernel_seconds();
      c0 = CpuSeconds();
      w0 = WallSeconds();
      device = kernel.Spread(f.min_distance);
      cpu += CpuSeconds() - c0;
      wall += WallSeconds() - w0;
      if (rep == 0) first_wall = wall;
      if (wall < kernel_wall) {
        gather_wall = g_wall;
        gather_device = g_device;
        spread_device = kernel.kernel_seconds() - g_device;
      }
      kernel_cpu = std::min(kernel_cpu, cpu);
      kernel_wall = std::min(kernel_wall, wall);
    }
    std::printf(
        "       kernel: gather %.3f s (device %.3f s), count + spread + read-back %.3f s (device %.3f s); "
        "first run %.3f s, its setup (compile, clear) %.3f s\n",
        gather_wall, gather_device, kernel_wall - gather_wall, spread_device, first_wall, setup_wall);
    const ooc::testing::ImageDifference d = ooc::testing::CompareImages(device.rgb, host.rgb);
    std::printf("%6u %9zu %9zu %9.3f %9.3f %9.3f %9.3f %9.2f %9.2f %10.3g %10.3g\n", n, f.view.samples.size(),
                lit, host_wall, host_cpu, kernel_wall, kernel_cpu, host_wall / kernel_wall,
                host_cpu / kernel_cpu, d.max_abs, d.rel_mse);
    std::printf("       compensated luminance: host %.9g, kernel %.9g (rel. diff %.3g), windows %u\n",
                host.luminance, device.luminance,
                host.luminance > 0 ? (device.luminance - host.luminance) / host.luminance : 0.0, windows);
    std::fflush(stdout);
  }
  return 0;
}
