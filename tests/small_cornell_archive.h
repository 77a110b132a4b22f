// A test suite's own small Cornell box archive (examples/cornell-box, 32x32, 3,000 VPLs, one
// bounce): prepped once in SetUpTestSuite into a temporary directory named by the suite and the
// process, removed in TearDownTestSuite. For end-to-end tests that render one archive many ways.
#pragma once

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <string>

#include "cornell_test_scenes.h"
#include "ooc/prep/build/build.h"

namespace ooc::testing {

class SmallCornellArchive : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    const std::string suite = ::testing::UnitTest::GetInstance()->current_test_suite()->name();
    dir_ = new std::filesystem::path(std::filesystem::temp_directory_path() /
                                     ("ooc_" + suite + "_" + std::to_string(::getpid())));
    std::filesystem::remove_all(*dir_);
    std::filesystem::create_directories(*dir_);
    prep::Build(CornellOptions(CornellBoxScene(), Archive(), 32, 3000, 1));
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    std::filesystem::remove_all(*dir_, ec);
    delete dir_;
    dir_ = nullptr;
  }
  static const std::filesystem::path& Dir() { return *dir_; }
  static std::filesystem::path Archive() { return *dir_ / "cb.ooc"; }

 private:
  static inline std::filesystem::path* dir_ = nullptr;
};

}  // namespace ooc::testing
