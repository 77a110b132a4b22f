// Helpers the end-to-end tests share for running the programs and reading what they wrote.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace ooc::testing {

// Runs a shell command line; returns its exit status (-1 when it did not exit normally, as for
// an abort).
inline int RunCommand(const std::string& command) {
  const int status = std::system(command.c_str());
  return status != -1 && WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

inline std::string ReadFile(const std::filesystem::path& path) {
  std::ifstream f(path);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}

// A render's stats report no Vulkan validation error, and under the validation CTest entries
// (OOC_VALIDATION=1) the layer was really on.
inline void ExpectNoValidationErrors(const nlohmann::json& stats, const std::string& name) {
  EXPECT_EQ(stats.value("validation_errors", ~std::uint64_t{0}), 0u) << name << ": Vulkan validation errors";
  const char* v = std::getenv("OOC_VALIDATION");
  if (v && std::string(v) == "1") {
    EXPECT_TRUE(stats.value("validation_enabled", false)) << name;
  }
}

}  // namespace ooc::testing
