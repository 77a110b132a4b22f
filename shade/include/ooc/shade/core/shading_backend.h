// ShadingBackend: what the out-of-core scheduler asks of the device side. The scheduler, the
// residency and the strategies are written against this interface only, so they build without
// Vulkan (shade/src/core and shade/src/strategies do not include it) and run with a fake in tests.
#pragma once

#include <cstdint>

#include "ooc/shade/core/travel_graph.h"

namespace ooc::shade {

// What the scheduler asks of the device side (the Vulkan renderer, or a fake in tests).
// Exceptions thrown by any method propagate out of Scheduler::Run unchanged.
class ShadingBackend {
 public:
  virtual ~ShadingBackend() = default;
  // Allocate `bytes` of device memory for block b and start reading it from the archive and
  // uploading it (the I/O thread + transfer queue); must not wait for the transfer. Returns
  // the device offset or handle the block's descriptor records (<= 2^56-1).
  virtual std::uint64_t BeginLoad(BlockId b, std::uint64_t bytes) = 0;
  // Block until the load of b begun by BeginLoad is complete and visible to kernels. Throws
  // ooc::Error (kBadInput for an unreadable block).
  virtual void WaitLoaded(BlockId b) = 0;
  // Release block b's device memory: it was evicted, and every Visit that used it finished.
  virtual void Free(BlockId b) = 0;
  // Allocate / release submatrix i's state (the samples' cuts with their occluded flags) of `bytes` bytes.
  virtual void AllocateState(std::uint32_t submatrix, std::uint64_t bytes) = 0;
  virtual void FreeState(std::uint32_t submatrix) = 0;
  // Run the kernels of `vertex`: SAMPLELIGHTCUTS when first_of_submatrix, VISIBILITYTEST
  // against its mesh block (none for kNoMeshBlock), INTEGRATE when last_of_submatrix. Its
  // blocks are resident and locked and stay so until FinishVisit returns. May return before the
  // kernels finish.
  virtual void Visit(std::uint32_t vertex, bool first_of_submatrix, bool last_of_submatrix) = 0;
  // Block until the kernels of Visit(vertex) are done. The default suits a synchronous Visit.
  virtual void FinishVisit(std::uint32_t /*vertex*/) {}
  // Seconds the backend's load path (read + upload) has been busy so far, for the hidden-I/O
  // fraction; 0 if it does not measure.
  virtual double IoBusySeconds() const { return 0; }
};

}  // namespace ooc::shade
