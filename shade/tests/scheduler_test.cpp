// OUTOFCORESHADING (Algorithm 3 of the paper) against a fake backend that checks, at every call, what
// the descriptors and locks say and keeps its own count of device bytes; and the in-core buffer
// bookkeeping (BlockResidency) on its own.
#include "ooc/shade/core/scheduler.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <set>
#include <thread>
#include <vector>

#include "ooc/format/error.h"
#include "ooc/shade/core/block_residency.h"
#include "ooc/shade/strategies/strategy.h"
#include "strategy_test_graphs.h"

namespace ooc::shade {
namespace {

TravelGraph RandomGraph(std::uint32_t submatrices, std::uint32_t mesh_blocks, std::uint32_t max_degree,
                        std::uint32_t seed, std::uint64_t state_bytes = 8) {
  std::mt19937 rng(seed);
  const std::vector<TravelVertex> vertices =
      testing::RandomVertices(submatrices, mesh_blocks, max_degree, rng);
  std::vector<std::uint64_t> sub(submatrices), state(submatrices, state_bytes), mesh(mesh_blocks);
  for (auto& b : sub) b = 100 + rng() % 1000;
  for (auto& b : mesh) b = 100 + rng() % 1000;
  return BuildGraph(vertices, sub, state, mesh);
}

// Records every call and checks the scheduler's promises at each one.
class FakeBackend : public ShadingBackend {
 public:
  FakeBackend(const TravelGraph& graph, std::uint64_t budget, std::uint64_t reserve)
      : graph_(graph), budget_(budget), device_bytes_(reserve), remaining_(graph.submatrix_count(), 0) {
    for (const TravelVertex& t : graph.vertices) ++remaining_[t.submatrix];
    peak_ = device_bytes_;
  }
  void Attach(const Scheduler* scheduler) { scheduler_ = scheduler; }

  std::uint64_t BeginLoad(BlockId b, std::uint64_t bytes) override {
    EXPECT_EQ(bytes, graph_.BlockBytes(b));
    EXPECT_FALSE(residency().in_core(b)) << "a block in core is loaded again";
    EXPECT_EQ(allocated_.count(Key(b)), 0u);
    allocated_.insert(Key(b));
    pending_.insert(Key(b));
    Hold(bytes);
    ++loads_;
    return next_address_ += 4096;
  }
  void WaitLoaded(BlockId b) override {
    EXPECT_TRUE(pending_.erase(Key(b))) << "waiting for a load that was not begun";
    const Descriptor& d = residency().descriptor(b);
    EXPECT_TRUE(d.io_locked() && !d.resident()) << "the descriptor must say: loading";
    if (wait_sleep_.count()) std::this_thread::sleep_for(wait_sleep_);
  }
  void Free(BlockId b) override {
    EXPECT_TRUE(allocated_.erase(Key(b))) << "freeing a block that is not allocated";
    EXPECT_EQ(pending_.count(Key(b)), 0u) << "freeing a block whose load is in flight";
    EXPECT_EQ(residency().lock_count(b), 0u) << "freeing a locked block";
    EXPECT_FALSE(residency().descriptor(b).resident());
    EXPECT_NE(Key(b), visiting_submatrix_key_);
    device_bytes_ -= graph_.BlockBytes(b);
    ++frees_;
  }
  void AllocateState(std::uint32_t submatrix, std::uint64_t bytes) override {
    EXPECT_EQ(bytes, graph_.state_bytes[submatrix]);
    EXPECT_TRUE(states_.insert(submatrix).second);
    Hold(bytes);
  }
  void FreeState(std::uint32_t submatrix) override {
    EXPECT_TRUE(states_.erase(submatrix));
    EXPECT_EQ(remaining_[submatrix], 0u) << "state freed before the submatrix's last vertex";
    device_bytes_ -= graph_.state_bytes[submatrix];
  }
  void Visit(std::uint32_t vertex, bool first, bool last) override {
    visits_.push_back(vertex);
    const TravelVertex& t = graph_.vertices[vertex];
    BlockId blocks[2];
    const int count = graph_.BlocksOf(vertex, blocks);
    for (int k = 0; k < count; ++k) {
      const Descriptor& d = residency().descriptor(blocks[k]);
      EXPECT_TRUE(d.resident()) << "vertex " << vertex << " visited with a block not resident";
      EXPECT_FALSE(d.io_locked());
      EXPECT_GT(residency().lock_count(blocks[k]), 0u)
          << "vertex " << vertex << " visited with an unlocked block";
      EXPECT_NE(d.address(), 0u);
      EXPECT_EQ(pending_.count(Key(blocks[k])), 0u);
    }
    EXPECT_TRUE(residency().descriptor(LightBlockId(t.submatrix)).gpu_write_locked());
    EXPECT_EQ(states_.count(t.submatrix), 1u) << "no state for submatrix " << t.submatrix;
    EXPECT_EQ(first, seen_.insert(t.submatrix).second) << "first_of_submatrix wrong at vertex " << vertex;
    EXPECT_EQ(last, --remaining_[t.submatrix] == 0) << "last_of_submatrix wrong at vertex " << vertex;
    if (first) ++firsts_;
    if (last) ++lasts_;
    visiting_submatrix_key_ = Key(LightBlockId(t.submatrix));
  }
  void FinishVisit(std::uint32_t) override { visiting_submatrix_key_ = kNoKey; }
  double IoBusySeconds() const override { return io_busy_; }

  const BlockResidency& residency() const { return scheduler_->residency(); }
  std::uint32_t Key(BlockId b) const { return graph_.BlockKey(b); }
  void Hold(std::uint64_t bytes) {
    device_bytes_ += bytes;
    peak_ = std::max(peak_, device_bytes_);
    EXPECT_LE(device_bytes_, budget_) << "the fake's own count passed the budget";
  }

  static constexpr std::uint32_t kNoKey = 0xFFFFFFFFu;
  const TravelGraph& graph_;
  const Scheduler* scheduler_ = nullptr;
  std::uint64_t budget_, device_bytes_, peak_ = 0, next_address_ = 0;
  std::set<std::uint32_t> allocated_, pending_, states_, seen_;
  std::vector<std::uint32_t> remaining_;
  std::vector<std::uint32_t> visits_;
  std::uint32_t visiting_submatrix_key_ = kNoKey;
  std::uint64_t loads_ = 0, frees_ = 0, firsts_ = 0, lasts_ = 0;
  std::chrono::microseconds wait_sleep_{0};
  double io_busy_ = 0;
};

struct RunResult {
  SchedulerStats stats;
  std::vector<std::uint32_t> visits;
  std::uint64_t fake_peak = 0, fake_loads = 0, fake_frees = 0;
};

RunResult RunScheduler(const TravelGraph& g, const std::vector<std::uint32_t>& path, std::uint64_t budget,
                       std::uint64_t reserve = 0) {
  FakeBackend backend(g, budget, reserve);
  Scheduler scheduler(g, path, backend, {budget, reserve, nullptr});
  backend.Attach(&scheduler);
  RunResult r;
  r.stats = scheduler.Run();
  r.visits = backend.visits_;
  r.fake_peak = backend.peak_;
  r.fake_loads = backend.loads_;
  r.fake_frees = backend.frees_;
  EXPECT_TRUE(backend.pending_.empty());
  EXPECT_TRUE(backend.states_.empty()) << "every state is freed at its submatrix's last vertex";
  EXPECT_EQ(backend.firsts_, g.submatrix_count());
  EXPECT_EQ(backend.lasts_, g.submatrix_count());
  return r;
}

std::uint64_t InCoreBudget(const TravelGraph& g, std::uint64_t reserve = 0) {
  std::uint64_t states = 0;
  for (std::uint64_t s : g.state_bytes) states += s;
  return g.TotalBlockBytes() + states + reserve;
}

TEST(Scheduler, VisitsEveryVertexOnceInPathOrderInCore) {
  const TravelGraph g = RandomGraph(60, 20, 5, 1);
  const auto path = SearchTravelPath(g, Strategy::kNaive1, {1});
  const std::uint64_t reserve = 1000;
  const RunResult r = RunScheduler(g, path, InCoreBudget(g, reserve), reserve);
  EXPECT_EQ(r.visits, path);
  EXPECT_EQ(r.stats.vertices_visited, g.vertex_count());
  EXPECT_EQ(r.stats.residency.evictions, 0u);
  // In core every block is loaded exactly once: the compulsory I/O.
  std::set<std::uint32_t> used;
  std::uint64_t used_bytes = 0;
  for (std::uint32_t v = 0; v < g.vertex_count(); ++v) {
    BlockId b[2];
    for (int k = 0, n = g.BlocksOf(v, b); k < n; ++k) {
      if (used.insert(g.BlockKey(b[k])).second) used_bytes += g.BlockBytes(b[k]);
    }
  }
  EXPECT_EQ(r.stats.residency.loads, used.size());
  EXPECT_EQ(r.stats.residency.bytes_loaded, used_bytes);
  EXPECT_EQ(r.fake_loads, used.size());
  // With room for everything, NEXTIO schedules every later vertex while the first one runs.
  EXPECT_EQ(r.stats.synchronous_vertices, 1u);
  EXPECT_EQ(r.stats.prefetched_vertices, g.vertex_count() - 1);
  EXPECT_LE(r.stats.residency.peak_bytes, InCoreBudget(g, reserve));
  EXPECT_EQ(r.stats.residency.peak_bytes, r.fake_peak);
}

TEST(Scheduler, EighthOfTheBlockBytesEvictsAndVisitsTheSame) {
  for (Strategy s : {Strategy::kNaive1, Strategy::kNaive2, Strategy::kMst}) {
    const TravelGraph g = RandomGraph(200, 60, 6, 2);
    const auto path = SearchTravelPath(g, s, {7});
    const std::uint64_t reserve = 500;
    const RunResult in_core = RunScheduler(g, path, InCoreBudget(g, reserve), reserve);
    const std::uint64_t budget = g.TotalBlockBytes() / 8;
    FakeBackend probe(g, budget, reserve);
    Scheduler check(g, path, probe, {budget, reserve, nullptr});
    ASSERT_GE(budget, check.PathPeakNeed()) << "the test graph must run at 1/8";
    const RunResult small = RunScheduler(g, path, budget, reserve);
    EXPECT_EQ(small.visits, in_core.visits) << StrategyName(s);
    EXPECT_EQ(small.visits, path);
    EXPECT_GT(small.stats.residency.evictions, 0u) << StrategyName(s);
    EXPECT_EQ(small.stats.residency.evictions, small.fake_frees);
    EXPECT_GT(small.stats.residency.bytes_loaded, in_core.stats.residency.bytes_loaded);
    EXPECT_LE(small.stats.residency.peak_bytes, budget);
    EXPECT_LE(small.fake_peak, budget);
    EXPECT_EQ(small.stats.residency.peak_bytes, small.fake_peak);
    EXPECT_GT(small.stats.prefetched_vertices, 0u) << "prefetch must still happen at 1/8";
    EXPECT_EQ(small.stats.prefetched_vertices + small.stats.synchronous_vertices, g.vertex_count());
  }
}

// At the smallest budget that works, every vertex after the first may have to be loaded by
// CHECKBLOCK itself; it must still run, in order, without passing the budget.
TEST(Scheduler, RunsAtTheSmallestBudgetThePathAllows) {
  const TravelGraph g = RandomGraph(80, 25, 5, 3);
  for (Strategy s : {Strategy::kNaive1, Strategy::kMst}) {
    const auto path = SearchTravelPath(g, s, {3});
    FakeBackend probe(g, UINT64_MAX, 0);
    const std::uint64_t budget = Scheduler(g, path, probe, {UINT64_MAX, 0, nullptr}).PathPeakNeed();
    const RunResult r = RunScheduler(g, path, budget);
    EXPECT_EQ(r.visits, path);
    EXPECT_LE(r.stats.residency.peak_bytes, budget);
    EXPECT_GT(r.stats.synchronous_vertices, 1u);
    EXPECT_GT(r.stats.residency.evictions, 0u);
  }
}

TEST(Scheduler, BudgetBelowTheLargestVertexFailsUpFront) {
  const TravelGraph g =
      BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 1}, {1, 1}}, {1000, 3000}, {10, 20}, {500, 700});
  const std::uint64_t reserve = 64;
  const std::uint64_t need = 3000 + 20 + 700 + reserve;  // vertex (1, 1) and the reserve
  EXPECT_EQ(BlockResidency::LargestVertexNeed(g, reserve), need);
  FakeBackend backend(g, need - 1, reserve);
  try {
    Scheduler scheduler(g, {0, 1, 2}, backend, {need - 1, reserve, nullptr});
    FAIL() << "the budget cannot hold vertex (1, 1)";
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    const std::string message = e.what();
    EXPECT_NE(message.find(std::to_string(need) + " B"), std::string::npos) << message;
    EXPECT_NE(message.find("submatrix 1 + mesh block 1"), std::string::npos) << message;
    EXPECT_NE(message.find("--device-budget"), std::string::npos) << message;
  }
  EXPECT_EQ(backend.loads_, 0u) << "up front: nothing loaded";
  EXPECT_NO_THROW(Scheduler(g, {0, 1, 2}, backend, {need, reserve, nullptr}));
}

// A path that interleaves submatrices keeps their states alive together; when they cannot fit
// the error comes before any work and names the path position.
TEST(Scheduler, PathKeepingTooManyStatesAliveFailsUpFront) {
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{{0, 0}, {0, 1}, {1, 0}, {1, 1}}, {100, 100},
                                   {1000, 1000}, {100, 100});
  FakeBackend backend(g, 1300, 0);
  // Submatrix by submatrix: one state at a time, 100 + 1000 + 100 = 1200 <= 1300.
  EXPECT_NO_THROW(Scheduler(g, {0, 1, 2, 3}, backend, {1300, 0, nullptr}));
  try {
    Scheduler(g, {0, 2, 1, 3}, backend, {1300, 0, nullptr});
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    EXPECT_NE(std::string(e.what()).find("travel path position 1"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("2 submatrix states alive"), std::string::npos) << e.what();
  }
}

TEST(Scheduler, FirstAndLastOfSubmatrixAndNoMeshBlockVertices) {
  // Submatrix 0 on mesh blocks 0 and 1, submatrix 1 without occluders, submatrix 2 on 1.
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{{0, 0}, {1, kNoMeshBlock}, {0, 1}, {2, 1}},
                                   {10, 10, 10}, {1, 1, 1}, {10, 10});
  struct Recorder : FakeBackend {
    using FakeBackend::FakeBackend;
    void Visit(std::uint32_t v, bool first, bool last) override {
      FakeBackend::Visit(v, first, last);
      flags.push_back({first, last});
    }
    std::vector<std::pair<bool, bool>> flags;
  };
  Recorder backend(g, 1000, 0);
  Scheduler scheduler(g, {0, 1, 2, 3}, backend, {1000, 0, nullptr});
  backend.Attach(&scheduler);
  const SchedulerStats stats = scheduler.Run();
  const std::vector<std::pair<bool, bool>> expected = {
      {true, false}, {true, true}, {false, true}, {true, true}};
  EXPECT_EQ(backend.flags, expected);
  EXPECT_EQ(stats.residency.loads, 5u);  // 3 light blocks + 2 mesh blocks
  EXPECT_EQ(stats.residency.peak_live_states, 3u);
  EXPECT_EQ(stats.residency.current_bytes, g.TotalBlockBytes()) << "blocks stay resident after the run";
  // After the run every block is resident, unlocked and on the LRU.
  for (std::uint32_t k = 0; k < g.block_count(); ++k) {
    const BlockId b = g.BlockOfKey(k);
    EXPECT_TRUE(scheduler.residency().descriptor(b).resident());
    EXPECT_EQ(scheduler.residency().lock_count(b), 0u);
    EXPECT_FALSE(scheduler.residency().descriptor(b).gpu_write_locked());
  }
  EXPECT_EQ(scheduler.residency().lru().size(), g.block_count());
}

TEST(Scheduler, StatsTimeWaitingAndHiddenFraction) {
  const TravelGraph g = RandomGraph(20, 8, 3, 4);
  const auto path = SearchTravelPath(g, Strategy::kNaive1, {1});
  FakeBackend backend(g, InCoreBudget(g), 0);
  backend.wait_sleep_ = std::chrono::microseconds(500);
  backend.io_busy_ = 10.0;  // the backend says its I/O path was busy 10 s
  std::uint32_t progress_calls = 0;
  Scheduler scheduler(g, path, backend, {InCoreBudget(g), 0, [&](std::uint32_t done, std::uint32_t total) {
                                           EXPECT_EQ(done, ++progress_calls);
                                           EXPECT_EQ(total, g.vertex_count());
                                         }});
  backend.Attach(&scheduler);
  const SchedulerStats stats = scheduler.Run();
  EXPECT_EQ(progress_calls, g.vertex_count());
  EXPECT_GE(stats.io_wait_s, 0.0005 * double(stats.residency.loads) * 0.9);
  EXPECT_GE(stats.total_s, stats.io_wait_s);
  EXPECT_DOUBLE_EQ(stats.io_busy_s, 10.0);
  EXPECT_NEAR(stats.io_hidden_fraction, 1.0 - stats.io_wait_s / 10.0, 1e-12);
  EXPECT_LT(stats.io_hidden_fraction, 1.0);
}

TEST(Scheduler, MaxPrefetchBoundsTheLoadsInFlight) {
  const TravelGraph g = RandomGraph(60, 20, 5, 6);
  const auto path = SearchTravelPath(g, Strategy::kMst, {2});
  struct Bounded : FakeBackend {
    using FakeBackend::FakeBackend;
    std::uint64_t BeginLoad(BlockId b, std::uint64_t bytes) override {
      // Vertices in flight: the one being visited plus at most 2 ahead, two blocks each.
      EXPECT_LE(pending_.size() + 1, 6u);
      max_pending = std::max<std::size_t>(max_pending, pending_.size() + 1);
      return FakeBackend::BeginLoad(b, bytes);
    }
    std::size_t max_pending = 0;
  };
  Bounded backend(g, InCoreBudget(g), 0);
  SchedulerOptions options{InCoreBudget(g), 0, nullptr};
  options.max_prefetch_vertices = 2;
  Scheduler scheduler(g, path, backend, options);
  backend.Attach(&scheduler);
  const SchedulerStats stats = scheduler.Run();
  EXPECT_EQ(backend.visits_, path);
  EXPECT_EQ(stats.synchronous_vertices, 1u);
  EXPECT_GT(backend.max_pending, 1u);
}

TEST(Scheduler, EmptyGraph) {
  const TravelGraph g = BuildGraph(std::vector<TravelVertex>{}, {}, {}, {});
  FakeBackend backend(g, 0, 0);
  Scheduler scheduler(g, {}, backend, {0, 0, nullptr});
  backend.Attach(&scheduler);
  EXPECT_EQ(scheduler.Run().vertices_visited, 0u);
}

// ---------------------------------------------------------------------------------------------
// BlockResidency on its own.

// Three submatrices of 100 B on one mesh block of 50 B.
TravelGraph ThreeSubmatrices() {
  return BuildGraph(std::vector<TravelVertex>{{0, 0}, {1, 0}, {2, 0}}, {100, 100, 100}, {0, 0, 0}, {50});
}

TEST(BlockResidency, DescriptorBitsFollowTheLoad) {
  const TravelGraph g = ThreeSubmatrices();
  BlockResidency r(g, 1000, 0);
  const BlockId b = LightBlockId(1);
  EXPECT_EQ(r.descriptor(b).bits(), 0u);
  r.Lock(b);
  r.BeginLoad(b, 0xABC000);
  EXPECT_TRUE(r.descriptor(b).io_locked());
  EXPECT_FALSE(r.descriptor(b).resident());
  EXPECT_EQ(r.descriptor(b).address(), 0xABC000u);
  EXPECT_TRUE(r.in_core(b));
  EXPECT_EQ(r.stats().current_bytes, 100u);
  r.CompleteLoad(b);
  EXPECT_FALSE(r.descriptor(b).io_locked());
  EXPECT_TRUE(r.descriptor(b).resident());
  EXPECT_FALSE(r.lru().Contains(g.BlockKey(b))) << "locked blocks are not evictable";
  r.SetGpuWriteLock(b, true);
  EXPECT_TRUE(r.descriptor(b).gpu_write_locked());
  r.SetGpuWriteLock(b, false);
  r.Unlock(b);
  EXPECT_TRUE(r.lru().Contains(g.BlockKey(b)));
  EXPECT_EQ(r.evictable_bytes(), 100u);
  EXPECT_EQ(r.stats().loads, 1u);
  EXPECT_EQ(r.stats().bytes_loaded, 100u);
}

TEST(BlockResidency, EvictsLeastRecentlyUsedUnlockedBlocks) {
  const TravelGraph g = ThreeSubmatrices();
  BlockResidency r(g, 250, 0);
  auto load = [&](BlockId b) {
    r.Lock(b);
    r.BeginLoad(b, 4096);
    r.CompleteLoad(b);
  };
  load(LightBlockId(0));
  load(MeshBlockId(0));
  r.Unlock(MeshBlockId(0));   // mesh block: least recently used
  r.Unlock(LightBlockId(0));  // then submatrix 0
  EXPECT_EQ(r.free_bytes(), 100u);
  // Vertex (1, 0) needs submatrix 1 (100 B): fits in the free space.
  EXPECT_EQ(r.MissingBytes(1, false), 100u);
  EXPECT_TRUE(r.HasEnoughBuffer(1, false));
  load(LightBlockId(1));
  EXPECT_EQ(r.free_bytes(), 0u);
  // Vertex (2, 0) needs submatrix 2; its mesh block is resident but its own, so only
  // submatrix 0 (100 B) may go: enough.
  EXPECT_TRUE(r.HasEnoughBuffer(2, false));
  r.Lock(LightBlockId(2));
  r.Lock(MeshBlockId(0));
  const auto evicted = r.MakeRoom(r.MissingBytes(2, false));
  ASSERT_EQ(evicted.size(), 1u);
  EXPECT_EQ(evicted[0], LightBlockId(0)) << "the mesh block was older but is locked";
  EXPECT_FALSE(r.descriptor(LightBlockId(0)).resident());
  EXPECT_EQ(r.descriptor(LightBlockId(0)).address(), 0u);
  EXPECT_EQ(r.stats().evictions, 1u);
  r.BeginLoad(LightBlockId(2), 8192);
  EXPECT_EQ(r.stats().peak_bytes, 250u);
  // Everything is locked now: vertex (0, 0) cannot get its 100 B.
  EXPECT_FALSE(r.HasEnoughBuffer(0, false));
}

TEST(BlockResidency, StateCountsAgainstTheBudget) {
  const TravelGraph g =
      BuildGraph(std::vector<TravelVertex>{{0, kNoMeshBlock}, {1, kNoMeshBlock}}, {100, 100}, {60, 60}, {});
  BlockResidency r(g, 300, 20);
  EXPECT_EQ(r.stats().current_bytes, 20u) << "the reserve is held from the start";
  EXPECT_EQ(r.MissingBytes(0, true), 160u);
  EXPECT_EQ(r.MissingBytes(0, false), 100u);
  r.AllocateState(0);
  r.Lock(LightBlockId(0));
  r.BeginLoad(LightBlockId(0), 1);
  r.CompleteLoad(LightBlockId(0));
  EXPECT_EQ(r.free_bytes(), 120u);
  EXPECT_FALSE(r.HasEnoughBuffer(1, true)) << "160 B needed, 120 free and nothing evictable";
  r.Unlock(LightBlockId(0));
  EXPECT_TRUE(r.HasEnoughBuffer(1, true)) << "submatrix 0 is evictable now; its state is not";
  EXPECT_EQ(r.MakeRoom(160).size(), 1u);
  r.AllocateState(1);
  EXPECT_EQ(r.stats().live_states, 2u);
  r.FreeState(0);
  r.FreeState(1);
  EXPECT_EQ(r.stats().current_bytes, 20u);
  EXPECT_EQ(r.stats().peak_live_states, 2u);
}

TEST(BlockResidency, BudgetBelowTheLargestVertexNamesTheSize) {
  const TravelGraph g = ThreeSubmatrices();
  try {
    BlockResidency r(g, 149, 0);
    FAIL();
  } catch (const Error& e) {
    EXPECT_EQ(e.code(), ExitCode::kResourceLimit);
    EXPECT_NE(std::string(e.what()).find("(150 B) needed by the largest vertex"), std::string::npos)
        << e.what();
  }
  EXPECT_NO_THROW(BlockResidency(g, 150, 0));
}

}  // namespace
}  // namespace ooc::shade
