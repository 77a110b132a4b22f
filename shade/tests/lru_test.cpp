// The LRU of unlocked in-core blocks (the paper's "Out-of-core Shading").
#include "ooc/shade/core/lru.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <list>
#include <random>

namespace ooc::shade {
namespace {

TEST(Lru, OrderFollowsTouches) {
  Lru lru(8);
  EXPECT_TRUE(lru.empty());
  EXPECT_FALSE(lru.PopLeastRecentlyUsed().has_value());
  lru.Touch(3);
  lru.Touch(5);
  lru.Touch(1);
  EXPECT_EQ(lru.Order(), (std::vector<std::uint32_t>{3, 5, 1}));
  lru.Touch(3);  // most recent again
  EXPECT_EQ(lru.Order(), (std::vector<std::uint32_t>{5, 1, 3}));
  lru.Touch(3);  // already the most recent: unchanged
  EXPECT_EQ(lru.Order(), (std::vector<std::uint32_t>{5, 1, 3}));
  EXPECT_EQ(lru.LeastRecentlyUsed(), 5u);
  EXPECT_EQ(lru.size(), 3u);
}

TEST(Lru, PopAndRemove) {
  Lru lru(8);
  for (std::uint32_t k : {0u, 1u, 2u, 3u}) lru.Touch(k);
  EXPECT_TRUE(lru.Remove(1));
  EXPECT_FALSE(lru.Remove(1));
  EXPECT_FALSE(lru.Contains(1));
  EXPECT_EQ(lru.PopLeastRecentlyUsed(), 0u);
  EXPECT_EQ(lru.PopLeastRecentlyUsed(), 2u);
  lru.Touch(1);
  EXPECT_EQ(lru.Order(), (std::vector<std::uint32_t>{3, 1}));
  EXPECT_TRUE(lru.Remove(1));  // the tail
  EXPECT_TRUE(lru.Remove(3));  // the head and last one
  EXPECT_TRUE(lru.empty());
  lru.Touch(7);
  EXPECT_EQ(lru.Order(), (std::vector<std::uint32_t>{7}));
}

TEST(Lru, AgreesWithAReferenceModel) {
  constexpr std::uint32_t kKeys = 64;
  Lru lru(kKeys);
  std::list<std::uint32_t> model;  // front = least recently used
  std::mt19937 rng(5);
  for (int step = 0; step < 20000; ++step) {
    const std::uint32_t key = rng() % kKeys;
    const auto it = std::find(model.begin(), model.end(), key);
    switch (rng() % 3) {
      case 0:
        if (it != model.end()) model.erase(it);
        model.push_back(key);
        lru.Touch(key);
        break;
      case 1:
        EXPECT_EQ(lru.Remove(key), it != model.end());
        if (it != model.end()) model.erase(it);
        break;
      default: {
        const auto popped = lru.PopLeastRecentlyUsed();
        ASSERT_EQ(popped.has_value(), !model.empty());
        if (popped) {
          EXPECT_EQ(*popped, model.front());
          model.pop_front();
        }
      }
    }
    ASSERT_EQ(lru.size(), model.size());
  }
  EXPECT_EQ(lru.Order(), std::vector<std::uint32_t>(model.begin(), model.end()));
}

}  // namespace
}  // namespace ooc::shade
